"""The application on top of the code location: the ``skillbank`` command (``cli``), the
in-process runner of ``skillbank run`` (``runner``), and the review web app
(``review_app`` + ``review_page/``)."""
