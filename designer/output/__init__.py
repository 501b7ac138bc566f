"""What a user reads: the summary, the figures and the HTML report (matplotlib lives here
and nowhere below)."""
