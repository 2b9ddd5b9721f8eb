"""A node whose destroy_node never returns, holding the GIL (as FastDDS does when it
hangs deleting a reader): the teardown watchdog of node_main must end the process."""
import sys, time
import rclpy
from rclpy.node import Node
from formation_base.node_main import run_node

class Hangs(Node):
    def __init__(self):
        super().__init__('hangs')
        self.create_timer(0.05, lambda: None)
    def destroy_node(self):
        while True:
            sum(range(10**7))    # holds the GIL in bytecode; faulthandler still fires
sys.exit(run_node(Hangs))
