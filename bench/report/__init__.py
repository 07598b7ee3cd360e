"""``bench report RUN``: a run as a self-contained HTML page (``html``) and JUnit XML
(``junit``), from its ``summary.json`` and recording (``source``)."""
