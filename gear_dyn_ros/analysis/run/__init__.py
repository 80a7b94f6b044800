"""Analysis of one recorded run: the full-rate block (``analyze``) or a compact recording
(``compact``), and what both share (``segments``)."""
