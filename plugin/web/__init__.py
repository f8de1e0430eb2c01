"""The browser review: a shot as glTF, its sound and frames, and the page that plays them."""
