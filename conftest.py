"""Test-session setup: a private ROS domain and loopback-only discovery for every test."""

import os

from pp_bringup.rosutil import claim_domain_id

# held (a lock file) for the whole session: no other pp process on the machine (another
# test run, a demo, a benchmark) gets this domain while the tests run
os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
