"""``sm_speed_supervisor_managed``: the sliding-mode speed supervisor as a managed (lifecycle) node.

Driven through the standard lifecycle services (``~/change_state``, ``~/get_state``, lifecycle_msgs;
docs/override.md#the-managed-node):

* unconfigured: parameters declared, nothing else; no publisher, no subscription.
* configure: the parameters are checked (a bad value: the transition fails, the node stays
  unconfigured), then everything the plain node has is created; inactive, every pair is answered
  with ``path_speed`` 0.
* activate: pairs answered as by ``sm_speed_supervisor``; the path speed rises from 0 (f_SM from 0
  through eq. (22), the override factor s from 0 at ``override_acceleration``).
* deactivate: the path speed ramps to 0 at ``max_deceleration`` (s to 0, one step per pair), then
  holds 0; pairs are still answered.
* cleanup: back to unconfigured (everything created at configure destroyed); shutdown: the process exits 0.
"""

import sys

from rclpy.logging import get_logger
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from sm_runtime import ros_io
from .node import SupervisorWiring
from .parameters import SPEC, TOPICS

#: The entities configure creates (and cleanup destroys): (property of rclpy's Node, its destroy method).
ENTITIES = (('publishers', 'destroy_publisher'), ('subscriptions', 'destroy_subscription'),
            ('timers', 'destroy_timer'), ('services', 'destroy_service'), ('clients', 'destroy_client'))


def refusing_invalid_transitions(change_state):
    """``~/change_state`` answering an invalid transition id with failure: rclpy 7.1.6's raises rcl's RCLError there
    (before any state changes), which ends the executor's spin and leaves the caller without a reply."""
    def callback(request, response):
        try:
            return change_state(request, response)
        except RuntimeError as exc:  # rcl's RCLError
            response.success = False
            get_logger('sm_speed_supervisor').warning(f'transition {request.transition.id} refused: {exc}')
            return response
    return callback


class ManagedSupervisorNode(SupervisorWiring, LifecycleNode, ros_io.NodeLifecycle):
    """The supervisor wired at configure, answering at activate; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('sm_speed_supervisor', **kwargs)
        for param in SPEC.params:  # checked at configure
            self.declare_parameter(param.name, param.default, ros_io.descriptor(param))
        ros_io.watch_parameters(self, SPEC, self.set_live)
        self.timers_first = True  # ros_io.spin: the wait-set executor (entities come and go while it spins)
        self.lifecycle_entities = self.entities()  # the lifecycle services: never destroyed here
        self.done = False
        change_state = next(srv for srv in self.services if srv.srv_name.endswith('/change_state'))
        change_state.callback = refusing_invalid_transitions(change_state.callback)

    def entities(self):
        return {name: set(getattr(self, name)) for name, _ in ENTITIES}

    def on_configure(self, state):
        values = {name: self.get_parameter(name).value for name in SPEC.names}
        try:
            SPEC.check(values)
        except ValueError as exc:
            self.get_logger().error(f'configure refused: {exc}')
            return TransitionCallbackReturn.FAILURE
        self.wire(values)
        self.runtime.set_active(False, at_once=True)  # inactive: every answer is 0
        self.get_logger().info(self.startup_line)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        self.runtime.set_active(True)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        self.runtime.set_active(False)
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        self.unwire()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        self.unwire()
        self.done = True  # ros_io.spin returns, the process exits 0
        return TransitionCallbackReturn.SUCCESS

    def unwire(self):
        """Destroy what configure created (back to unconfigured)."""
        if self.runtime is None:
            return
        self.close()
        for name, destroy in ENTITIES:
            for entity in set(getattr(self, name)) - self.lifecycle_entities[name]:
                getattr(self, destroy)(entity)
        self.runtime = None


HELP = ros_io.help_text('sm_speed_supervisor_managed', __doc__.strip().splitlines()[0], TOPICS, SPEC)


def main(args=None):
    sys.exit(ros_io.run_node(ManagedSupervisorNode, args, HELP))


if __name__ == '__main__':
    main()
