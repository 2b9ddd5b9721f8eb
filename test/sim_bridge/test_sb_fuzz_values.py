"""What the fuzzer counts as a bad parameter value: a value a node must accept is never
sent as one (it would be reported as an accepted bad input)."""
import random

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, ParameterValue

from sim_bridge.tools.fuzz_surface import bad_values


def _kinds(descriptor, current):
    return {value.type for _label, value in bad_values(descriptor, current, random.Random(1))}


def test_a_dynamically_typed_list_of_numbers_may_be_given_as_integers():
    current = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                             double_array_value=[0.0, 0.0])
    dynamic = _kinds(ParameterDescriptor(dynamic_typing=True), current)
    assert ParameterType.PARAMETER_INTEGER_ARRAY not in dynamic   # [1, 2] is a point too
    assert ParameterType.PARAMETER_STRING in dynamic               # a string is not
    typed = _kinds(ParameterDescriptor(type=ParameterType.PARAMETER_DOUBLE_ARRAY), current)
    assert ParameterType.PARAMETER_INTEGER_ARRAY in typed          # a declared type is kept


def test_a_read_only_parameter_refuses_even_its_own_value():
    current = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1.5)
    values = bad_values(ParameterDescriptor(read_only=True), current, random.Random(1))
    assert [v for _label, v in values] == [current]
