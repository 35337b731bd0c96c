

def test_branching_arm_is_refused_naming_the_tools(tmp_path):
    arm = ('<body name="{n}" pos="0.1 0 0"><joint name="{n}1" axis="0 1 0" range="-1 1"/>'
           '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'
           '<body name="{n}_tip" pos="0.2 0 0"><joint name="{n}2" axis="0 1 0" range="-1 1"/>'
           '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/></body></body>')
    text = ARM_TEMPLATE.format(tip=arm.format(n="left") + arm.format(n="right"))
    with pytest.raises(DescriptionError, match=r"body 'l3': branches into \['left1', "
                       r"'right1'\]: not a serial chain .*robot.tool_body = 'left_tip' or "
                       r"robot.tool_body = 'right_tip'"):
        load_description(write(tmp_path, "t.xml", text))


def test_autolimits_false_needs_limited(tmp_path):
    text = ARM_TEMPLATE.format(tip='<site name="s1" pos="0.2 0 0"/>').replace(
        '<compiler angle="radian"/>', '<compiler angle="radian" autolimits="false"/>')
    with pytest.raises(DescriptionError, match=r"joint 'a' range: is given without "
                                               r'limited="true" under <compiler '
                                               r'autolimits="false">'):
        load_description(write(tmp_path, "t.xml", text))
    text = text.replace('range="-3 3"', 'limited="true" range="-3 3"').replace(
        'ctrlrange="-10 10"', 'ctrllimited="true" ctrlrange="-10 10"')
    desc = load_description(write(tmp_path, "t.xml", text))
    assert [(j.lower, j.upper, j.voltage_limit) for j in desc.joints] == [(-3, 3, 10)] * 3
