"""A node that finishes its job and then hangs on its way out (in on_stop, as the plant
could in its report delivery); it bounds its way out with exit_limit_s."""
import sys
from rclpy.node import Node
from formation_base.node_main import run_node

class DoneThenHangs(Node):
    exit_limit_s = 2.0
    def __init__(self):
        super().__init__('done_then_hangs')
        self.finished = False
        self.create_timer(0.5, self._finish)
    def _finish(self):
        self.finished = True
    def on_stop(self, reason):
        while True:
            sum(range(10**7))    # holds the GIL in bytecode; faulthandler still fires
sys.exit(run_node(DoneThenHangs))
