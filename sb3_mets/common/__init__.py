"""Parts several tools and algorithms share."""
