"""Hardware-in-the-loop: the C controller as its own process over a socket."""
