"""planning layer of autoski (DESIGN.md section 2)."""
