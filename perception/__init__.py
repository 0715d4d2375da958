"""perception layer of autoski (DESIGN.md section 2)."""
