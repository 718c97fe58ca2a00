"""The paper's user study as a kit: the tablet records consented tasks
(:mod:`anyuser.service.tablet.study`), :mod:`anyuser.study.report` makes the table and the expert's
rating sheet from them."""
