"""Vehicle files: reading, writing and describing them."""
