"""The robot service: a worker per robot on Zenoh (:mod:`~anyuser.service.worker`,
:mod:`~anyuser.service.jobrun`), its SQLite journal (:mod:`~anyuser.service.journal`),
the key space and sessions (:mod:`~anyuser.service.transport`), the Python client
(:mod:`~anyuser.service.client`) and the tablet page bridge (:mod:`~anyuser.service.tablet`).
"""
