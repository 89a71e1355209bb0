"""Settings every test shares.

Hypothesis runs without its per-example deadline: the deadline is a timing assertion, and on
a machine whose cores are busy with other work an example that normally takes 40 ms can take
300 ms. Speed is measured in benchmarks/, never asserted by a test.
"""

from hypothesis import settings

settings.register_profile("zenfleet", deadline=None)
settings.load_profile("zenfleet")
