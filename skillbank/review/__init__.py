"""The person in the loop: the decision format and its files, the review queue, and the
task programs confirmed decisions make."""
