"""Test-session setup: a private ROS domain and loopback-only discovery for every test."""

import os

from pp_common.domains import claim_domain_id

# held (a lock file) for the whole session: no other pp process on the machine (another
# test run, a demo, a benchmark) gets this domain while the tests run
os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)


# --- markers by kind (pytest.ini registers them; README: the unit layer alone) -------------
#: root test/ folders and the marker their tests get
FOLDER_MARKERS = {'graph': 'graph', 'data': 'slow'}
#: a test module that starts node processes or a ROS graph is a graph test wherever it is
GRAPH_WORDS = ('GraphHarness', 'ProcessGroup', 'rclpy.init(', "'pp_bringup.cli', 'demo'")
#: a test module that reads the real recordings beside the checkout (../shared/data/real)
REAL_DATA_WORDS = ('data/real', "'real'")
_SOURCES = {}


def _source(path) -> str:
    if path not in _SOURCES:
        try:
            _SOURCES[path] = open(path, encoding='utf-8').read()
        except OSError:
            _SOURCES[path] = ''
    return _SOURCES[path]


def pytest_collection_modifyitems(config, items):
    import pytest
    root = os.path.dirname(os.path.abspath(__file__))
    for item in items:
        path = str(item.path)
        rel = os.path.relpath(path, root).split(os.sep)
        if rel[0] == 'test' and len(rel) > 2 and rel[1] in FOLDER_MARKERS:
            item.add_marker(getattr(pytest.mark, FOLDER_MARKERS[rel[1]]))
        text = _source(path)
        if any(w in text for w in GRAPH_WORDS):
            item.add_marker(pytest.mark.graph)
        if any(w in text for w in REAL_DATA_WORDS) and 'shared' in text:
            item.add_marker(pytest.mark.real_data)
