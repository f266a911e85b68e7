// What the queue and the recording page share: the message line, and the reviewer's name.
// The name is remembered in this browser (localStorage) and never guessed: a page without
// one asks for it, and nothing is submitted until it is given (what was entered stays).
"use strict";

const REVIEWER_KEY = "skillbank.reviewer";

function say(text, kind) {
  const m = document.getElementById("message");
  m.textContent = text; m.className = `message ${kind}`;
}

function askForName(field) {
  field.classList.add("missing");
  document.getElementById("reviewer-note").textContent = "Who is reviewing? Your name is remembered in this browser.";
}

function remember(field) {
  const name = field.value.trim();
  if (!name) return "";
  localStorage.setItem(REVIEWER_KEY, name);
  field.classList.remove("missing");
  document.getElementById("reviewer-note").textContent = "";
  return name;
}

// the name to submit under, or "" (and the page asks for it)
function reviewerName() {
  const field = document.getElementById("reviewer");
  const name = remember(field);
  if (!name) {
    askForName(field);
    field.focus();
    say("Not submitted: enter your name first (every decision records who made it).", "error");
  }
  return name;
}

(() => {
  const field = document.getElementById("reviewer");
  field.value = localStorage.getItem(REVIEWER_KEY) || "";
  if (!field.value) askForName(field);
  field.addEventListener("input", () => remember(field));  // as typed: the page settles before a click
})();
