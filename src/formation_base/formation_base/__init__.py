"""The shared base of the formation stack.

Pure modules (numpy only, no rclpy): ``checks`` (argument checks), ``parameters``
(parameter specs and the one configuration error), ``planar`` (the planar state every
package exchanges), ``stamps`` (exact integer-nanosecond stamps, pairing by stamp),
``interfaces`` (topic and joint names, cm_state keys, modes, the node graph) and ``cdr``
(the CDR bytes of the messages every period carries, read and written without rclpy).

rclpy modules: ``ros_parameters`` (declaring and guarding parameters), ``qos`` (the QoS
profiles), ``messages`` (conversions to and from ROS messages), ``node_main`` (the
``main()`` of every node), ``container`` (several nodes in one process),
``in_process`` (their direct delivery to each other in lockstep; ``FormationNode``, the
Node every node of the stack derives from) and ``lazy_output`` (a topic only bags and
tools read, built once someone listens).
"""
