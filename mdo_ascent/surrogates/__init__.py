"""Response surfaces for physical data (aero, wind)."""
