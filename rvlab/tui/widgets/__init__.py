"""Small widgets of the lab, one per module; they know nothing about the loop, only plain data."""
