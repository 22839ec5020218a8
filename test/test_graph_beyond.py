"""Beyond the paper through the real graph: the acceleration-limited stage in the controller node and the smooth
switching law in the supervisor node equal the batch engine."""

import numpy as np
import pytest

from bringup_scripts.experiments.batch import run_batch
from bringup_scripts.experiments.graph import run_graph
from bringup_scripts.experiments.scenarios import paper_case
from bringup_scripts.experiments.trace import FIELDS, summarize

pytestmark = pytest.mark.graph   # the three nodes through bringup


@pytest.mark.slow
@pytest.mark.parametrize('switching', ['paper', 'smooth'])
def test_graph_with_acceleration_limits_equals_batch(tmp_path, switching, ros_domain):
    config = paper_case('regular', 4).with_options(2.0, switching)
    graph, _ = run_graph(config, str(tmp_path), domain_id=ros_domain)
    batch = run_batch(config)
    assert len(graph) == len(batch) > 5000
    for name in FIELDS:
        np.testing.assert_allclose(graph[name], batch[name], rtol=0, atol=1e-9, err_msg=name)
    assert max(summarize(graph, config)['max_abs_qddot_ds']) <= 2.0 * (1 + 1e-9)
