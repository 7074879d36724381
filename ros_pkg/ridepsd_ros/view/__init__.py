"""The operator's live view: a web page over the node's topics or a recorded run
(``ridepsd view``); see ``docs/view.md``."""
