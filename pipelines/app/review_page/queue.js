// The queue page: "confirm every unflagged single skill" in one click. Each recording gets
// its own decision on the server; the answer names what was confirmed and what was refused
// and why, written as text only.
"use strict";

function showBatch(out) {
  const lines = [`Confirmed ${out.confirmed.length} single-skill recording(s) as ${out.reviewer}.`,
                 ...out.refused.map(r => `Refused ${r.recording_id}: ${r.reason}`)];
  document.getElementById("batch-result").replaceChildren(...lines.map(l => {
    const p = document.createElement("p"); p.className = "batch-line"; p.textContent = l; return p;
  }));
  const done = new Set(out.confirmed.map(c => c.recording_id));
  for (const row of document.querySelectorAll("#queue tbody tr")) {
    if (done.has(row.dataset.recording)) { const cell = row.querySelector(".status"); cell.textContent = "pending"; cell.className = "status pending"; }
  }
  say(out.refused.length ? `${out.refused.length} refused (see below); the others are confirmed.` : "All confirmed.", out.refused.length ? "error" : "ok");
}

document.getElementById("confirm-unflagged").addEventListener("click", async () => {
  const reviewer = reviewerName();
  if (!reviewer) return;
  const answer = await fetch("/api/confirm-unflagged", {method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify({reviewer})});
  const out = await answer.json();
  if (!answer.ok) { say(`Nothing confirmed: ${out.error}`, "error"); return; }
  showBatch(out);
});
