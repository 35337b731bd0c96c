<!-- Broken on purpose (tests/test_mjcf.py): a URDF, not an MJCF. -->
<robot name="x"><link name="a"/></robot>
