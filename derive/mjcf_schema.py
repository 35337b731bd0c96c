"""The attributes MuJoCo accepts on the MJCF elements :mod:`derive.mjcf` reads.

Taken from MuJoCo 4.2's own schema (``mujoco.mj_printSchema``): an attribute outside
these sets is one MuJoCo refuses, so the reader refuses it too, naming it, rather than
read past a typo (``<body class>`` for ``childclass``, ``<joint euler>``). Keys: the
element's tag; ``default/<tag>`` inside ``<default>``; ``equality/<tag>``.
"""

ACTUATOR_TAGS = ("general", "motor", "position", "velocity", "intvelocity", "orientation",
                 "pid", "damper", "cylinder", "muscle", "adhesion", "dcmotor", "plugin")

SCHEMA = {
    "body": frozenset((
        "axisangle childclass euler fuse gravcomp mocap name pos quat simple "
        "sleep user xyaxes zaxis").split()),
    "joint": frozenset((
        "actuatorfrclimited actuatorfrcrange actuatorgravcomp armature axis class "
        "damping frictionloss group limited margin name pos range ref "
        "solimpfriction solimplimit solreffriction solreflimit springdamper "
        "springref springyield stiffness type user").split()),
    "freejoint": frozenset((
        "align group name").split()),
    "inertial": frozenset((
        "axisangle diaginertia euler fullinertia mass pos quat xyaxes zaxis").split()),
    "site": frozenset((
        "axisangle class euler fromto group material mesh name pos quat rgba size "
        "type user xyaxes zaxis").split()),
    "geom": frozenset((
        "adhesion axisangle castshadow class conaffinity condim contype density "
        "euler fitscale fluidcoef fluidshape friction fromto gap group hfield "
        "margin mass material mesh name pos priority quat rgba shellinertia size "
        "solimp solmix solref surfacevel type user xyaxes zaxis").split()),
    "general": frozenset((
        "actdim actearly actlimited actrange armature biasprm biastype body class "
        "cranklength cranksite ctrllimited ctrlrange damping delay dynprm dyntype "
        "ffrange forcelimited forcerange gainprm gaintype gear group inheritrange "
        "input interp joint jointinparent lengthrange name nsample refsite site "
        "slidersite tendon user velrange").split()),
    "motor": frozenset((
        "armature class cranklength cranksite ctrllimited ctrlrange damping delay "
        "forcelimited forcerange gear group interp joint jointinparent "
        "lengthrange name nsample refsite site slidersite tendon user").split()),
    "position": frozenset((
        "armature class cranklength cranksite ctrllimited ctrlrange damping "
        "dampratio delay forcelimited forcerange gear group inheritrange interp "
        "joint jointinparent kp kv lengthrange name nsample refsite site "
        "slidersite tendon timeconst user").split()),
    "velocity": frozenset((
        "armature class cranklength cranksite ctrllimited ctrlrange damping delay "
        "forcelimited forcerange gear group interp joint jointinparent kv "
        "lengthrange name nsample refsite site slidersite tendon user").split()),
    "intvelocity": frozenset((
        "actlimited actrange armature class cranklength cranksite ctrllimited "
        "ctrlrange damping dampratio delay forcelimited forcerange gear group "
        "inheritrange interp joint jointinparent kp kv lengthrange name nsample "
        "refsite site slidersite tendon user").split()),
    "orientation": frozenset((
        "class ctrlrange dampratio delay forcelimited forcerange group input "
        "interp joint kp kv name nsample refsite site user").split()),
    "pid": frozenset((
        "armature class cranklength cranksite ctrllimited ctrlrange damping "
        "dampratio delay ffrange forcelimited forcerange gear group imax "
        "inheritrange input interp joint jointinparent ki kp kv lengthrange name "
        "nsample posrange refsite site slewmax slidersite tendon user velrange").split()),
    "damper": frozenset((
        "armature class cranklength cranksite ctrlrange damping delay "
        "forcelimited forcerange gear group interp joint jointinparent kv "
        "lengthrange name nsample refsite site slidersite tendon user").split()),
    "cylinder": frozenset((
        "area armature bias class cranklength cranksite ctrllimited ctrlrange "
        "damping delay diameter forcelimited forcerange gear group interp joint "
        "jointinparent lengthrange name nsample refsite site slidersite tendon "
        "timeconst user").split()),
    "muscle": frozenset((
        "armature class cranklength cranksite ctrllimited ctrlrange damping delay "
        "force forcelimited forcerange fpmax fvmax gear group interp joint "
        "jointinparent lengthrange lmax lmin name nsample range scale slidersite "
        "tausmooth tendon timeconst user vmax").split()),
    "adhesion": frozenset((
        "body class ctrlrange delay forcelimited forcerange gain group interp "
        "name nsample user").split()),
    "dcmotor": frozenset((
        "armature class cogging controller cranklength cranksite ctrllimited "
        "ctrlrange damping delay gear group inductance input interp joint "
        "jointinparent lengthrange lugre motorconst name nominal nsample refsite "
        "resistance saturation site slidersite tendon thermal user").split()),
    "plugin": frozenset((
        "actdim actearly actlimited actrange armature class cranklength cranksite "
        "ctrllimited ctrlrange damping delay dynprm dyntype forcelimited "
        "forcerange gear group instance interp joint jointinparent lengthrange "
        "name nsample plugin site slidersite tendon user").split()),
    "equality/joint": frozenset((
        "active class joint1 joint2 name polycoef solimp solref").split()),
    "equality/weld": frozenset((
        "active anchor body1 body2 class name relpose site1 site2 solimp solref "
        "torquescale").split()),
    "equality/connect": frozenset((
        "active anchor body1 body2 class name site1 site2 solimp solref").split()),
    "equality/tendon": frozenset((
        "active class name polycoef solimp solref tendon1 tendon2").split()),
    "equality/flex": frozenset((
        "active class flex name solimp solref").split()),
    "equality/flexstrain": frozenset((
        "active cell class flex name solimp solref").split()),
    "default/joint": frozenset((
        "actuatorfrclimited actuatorfrcrange actuatorgravcomp armature axis "
        "damping frictionloss group limited margin pos range ref solimpfriction "
        "solimplimit solreffriction solreflimit springdamper springref "
        "springyield stiffness type user").split()),
    "default/geom": frozenset((
        "adhesion axisangle castshadow conaffinity condim contype density euler "
        "fitscale fluidcoef fluidshape friction fromto gap group hfield margin "
        "mass material mesh pos priority quat rgba shellinertia size solimp "
        "solmix solref surfacevel type user xyaxes zaxis").split()),
    "default/site": frozenset((
        "axisangle euler fromto group material mesh pos quat rgba size type user "
        "xyaxes zaxis").split()),
    "default/general": frozenset((
        "actdim actearly actlimited actrange armature biasprm biastype "
        "cranklength ctrllimited ctrlrange damping delay dynprm dyntype ffrange "
        "forcelimited forcerange gainprm gaintype gear group inheritrange input "
        "interp nsample user velrange").split()),
    "default/motor": frozenset((
        "armature cranklength ctrllimited ctrlrange damping delay forcelimited "
        "forcerange gear group interp nsample user").split()),
    "default/position": frozenset((
        "armature cranklength ctrllimited ctrlrange damping dampratio delay "
        "forcelimited forcerange gear group inheritrange interp kp kv nsample "
        "timeconst user").split()),
    "default/velocity": frozenset((
        "armature cranklength ctrllimited ctrlrange damping delay forcelimited "
        "forcerange gear group interp kv nsample user").split()),
    "default/intvelocity": frozenset((
        "actlimited actrange armature cranklength ctrllimited ctrlrange damping "
        "dampratio delay forcelimited forcerange gear group inheritrange interp "
        "kp kv nsample user").split()),
    "default/orientation": frozenset((
        "ctrlrange dampratio delay forcelimited forcerange group input interp kp "
        "kv nsample user").split()),
    "default/pid": frozenset((
        "armature cranklength ctrllimited ctrlrange damping dampratio delay "
        "ffrange forcelimited forcerange gear group imax inheritrange input "
        "interp ki kp kv nsample posrange slewmax user velrange").split()),
    "default/damper": frozenset((
        "armature cranklength ctrlrange damping delay forcelimited forcerange "
        "gear group interp kv nsample user").split()),
    "default/cylinder": frozenset((
        "area armature bias cranklength ctrllimited ctrlrange damping delay "
        "diameter forcelimited forcerange gear group interp nsample timeconst "
        "user").split()),
    "default/muscle": frozenset((
        "armature cranklength ctrllimited ctrlrange damping delay force "
        "forcelimited forcerange fpmax fvmax gear group interp lmax lmin nsample "
        "range scale timeconst user vmax").split()),
    "default/adhesion": frozenset((
        "ctrlrange delay forcelimited forcerange gain group interp nsample user").split()),
    "default/dcmotor": frozenset((
        "armature cogging controller cranklength ctrllimited ctrlrange damping "
        "delay gear group inductance input interp lugre motorconst nominal "
        "nsample resistance saturation thermal user").split()),
}
