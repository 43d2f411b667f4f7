<mujoco model="steerable_nips">
  <!-- The mechanism only: two steerable, driven nip wheels, each on a vertical carriage loaded
       by a nip-force actuator. The sheet, platen, lights and cameras live in scene.xml and in
       the generated sheet (twin/plants/mujoco/mjcf.py). Frame: x lateral, y along travel, z up (the paper's
       i_f, j_f, k_f). Wheel 1 (left) at x = -b, wheel 2 (right) at x = +b; b = 0.1 m here and
       rescaled from the scenario by twin/plants/mujoco/mjcf.py. -->
  <compiler angle="radian" autolimits="true"/>

  <!-- Settings chosen by measurement (models/README.md): elliptic cones (the nips' creep law
       is realised in their friction rows, twin/plants/mujoco/nip_law.py, which also opens the cone there);
       impratio 1 (the law writes the nips' friction rows itself; 100 for MuJoCo's own soft
       friction, set by twin/plants/mujoco/mjcf.py); Newton solves the small, stiff problem in a few
       iterations; Euler integrates what the solve assumed (the wheels' servo damping
       explicitly: implicitfast integrates it after the solve, and the nips' along-heading law
       then ran 10-15 % off while the traction changed; MuJoCo 4's discrete integrator
       recomputes the rows in mj_step2). The Jacobian is dense (twin/plants/mujoco/mjcf.py, for the strips:
       the law rotates the nips' rows in it). Islands are off: with them MuJoCo keeps a
       transposed copy of the Jacobian that Python cannot update. The midphase is off: a
       handful of geoms, so the bounding-volume tree costs more than it saves (the physics
       step 12 % faster, results bitwise equal; models/README.md). -->
  <option timestep="1e-4" integrator="Euler" cone="elliptic" impratio="1" solver="Newton"
          iterations="50" tolerance="1e-10" gravity="0 0 -9.81">
    <flag island="disable" midphase="disable"/>
  </option>

  <asset>
    <material name="steel" rgba="0.55 0.55 0.6 1"/>
    <material name="fork" rgba="0.3 0.3 0.35 1"/>
    <material name="rubber" rgba="0.15 0.15 0.15 1"/>
    <material name="contact_mark" rgba="1 0.2 0.2 1"/>
  </asset>

  <default>
    <default class="nip">
      <default class="carriage">
        <!-- Loaded from above by the nip-force actuator; damping keeps the carriage from
             bouncing on the stiff soft-contact (no physical meaning beyond that). -->
        <joint type="slide" axis="0 0 1" range="-0.01 0.01" damping="5"/>
        <geom type="box" size="0.006 0.006 0.006" mass="0.05" contype="0" conaffinity="0"
              material="steel"/>
      </default>
      <default class="steer">
        <!-- Axis -z: steering angles are clockwise (docs/model.md, "Wheel frame"), so a
             positive steer turns the rolling direction from +y towards +x. Armature stands in
             for the steering motor's rotor inertia. -->
        <joint type="hinge" axis="0 0 -1" armature="2e-6" damping="0"/>
        <geom type="cylinder" size="0.004 0.008" mass="0.02" contype="0" conaffinity="0"
              material="fork"/>
      </default>
      <default class="roll">
        <!-- Axle along the steered frame's x (i_k): a positive rolling rate moves the wheel's
             bottom along +j_k, carrying the sheet with it (eqs 3-4 with docs/model.md's
             correction 1). -->
        <joint type="hinge" axis="1 0 0" armature="2e-6" damping="0"/>
      </default>
      <default class="wheel">
        <!-- A sphere: a point-like contact directly under the steering axis, so steering does
             not move the contact point. priority="2" makes the wheel's friction the contact's
             (set from the scenario); condim 3: sliding friction, no torsional resistance. -->
        <geom type="sphere" size="0.02" mass="0.03" condim="3" priority="2" friction="1 0 0"
              contype="1" conaffinity="4" material="rubber"/>
        <site size="0.002" material="contact_mark"/>
      </default>
    </default>
    <!-- Actuator gains (models/README.md item 11; the scenario's [actuation] rescales them,
         twin/plants/mujoco/mjcf.py). Nip force: ctrl in N, negative pushes down (range set from the load). -->
    <default class="nip_force">
      <motor ctrlrange="-20 5"/>
    </default>
    <default class="drive">
      <!-- Rolling: a velocity servo on the commanded rolling rate (the integral of u1, u2). -->
      <velocity kv="0.05"/>
    </default>
    <default class="steer_position">
      <!-- Steering: a PD servo on the commanded angle and rate (integrals of u3, u4). -->
      <position kp="20"/>
    </default>
    <default class="steer_rate">
      <velocity kv="0.02"/>
    </default>
    <default class="feedforward">
      <!-- ctrl = I u, I the joint's effective inertia (computed at load time): the paper's
           input is an acceleration (J eta_dot = u, eq 14); the servos correct the rest. -->
      <motor/>
    </default>
  </default>

  <worldbody>
    <body name="left_carriage" childclass="nip" pos="-0.1 0 0.0201">
      <joint name="left_carriage_joint" class="carriage"/>
      <geom class="carriage" pos="0 0 0.03"/>
      <body name="left_fork">
        <joint name="left_steer_joint" class="steer"/>
        <geom class="steer" pos="0 0 0.025"/>
        <body name="left_wheel">
          <joint name="left_roll_joint" class="roll"/>
          <geom name="left_wheel" class="wheel"/>
          <site name="left_contact" class="wheel" pos="0 0 -0.02"/>
        </body>
      </body>
    </body>
    <body name="right_carriage" childclass="nip" pos="0.1 0 0.0201">
      <joint name="right_carriage_joint" class="carriage"/>
      <geom class="carriage" pos="0 0 0.03"/>
      <body name="right_fork">
        <joint name="right_steer_joint" class="steer"/>
        <geom class="steer" pos="0 0 0.025"/>
        <body name="right_wheel">
          <joint name="right_roll_joint" class="roll"/>
          <geom name="right_wheel" class="wheel"/>
          <site name="right_contact" class="wheel" pos="0 0 -0.02"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_nip_force" class="nip_force" joint="left_carriage_joint"/>
    <motor name="right_nip_force" class="nip_force" joint="right_carriage_joint"/>
    <velocity name="left_drive" class="drive" joint="left_roll_joint"/>
    <velocity name="right_drive" class="drive" joint="right_roll_joint"/>
    <motor name="left_drive_torque" class="feedforward" joint="left_roll_joint"/>
    <motor name="right_drive_torque" class="feedforward" joint="right_roll_joint"/>
    <motor name="left_steer_torque" class="feedforward" joint="left_steer_joint"/>
    <motor name="right_steer_torque" class="feedforward" joint="right_steer_joint"/>
    <position name="left_steer" class="steer_position" joint="left_steer_joint"/>
    <velocity name="left_steer_rate" class="steer_rate" joint="left_steer_joint"/>
    <position name="right_steer" class="steer_position" joint="right_steer_joint"/>
    <velocity name="right_steer_rate" class="steer_rate" joint="right_steer_joint"/>
  </actuator>
  <!-- No sensors: the twin measures from the simulation's state (twin/plants/mujoco/plant.py). -->
</mujoco>
