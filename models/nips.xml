<mujoco model="steerable_nips">
  <!-- The mechanism only: two steerable, driven nip wheels, each on a vertical carriage loaded
       by a nip-force actuator. The sheet, platen, lights and cameras live in scene.xml and in
       the generated sheet (twin/mjcf.py). Frame: x lateral, y along travel, z up (the paper's
       i_f, j_f, k_f). Wheel 1 (left) at x = -b, wheel 2 (right) at x = +b; b = 0.1 m here and
       rescaled from the scenario by twin/mjcf.py. -->
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="nip">
      <default class="carriage">
        <!-- Loaded from above by the nip-force actuator; damping keeps the carriage from
             bouncing on the stiff soft-contact (no physical meaning beyond that). -->
        <joint type="slide" axis="0 0 1" range="-0.01 0.01" damping="5"/>
        <geom type="box" size="0.006 0.006 0.006" mass="0.05" contype="0" conaffinity="0"
              rgba="0.55 0.55 0.6 1"/>
      </default>
      <default class="steer">
        <!-- Axis -z: steering angles are clockwise (ERRATA, conventions), so a positive steer
             turns the rolling direction from +y towards +x. Armature stands in for the
             steering motor's rotor inertia. -->
        <joint type="hinge" axis="0 0 -1" armature="2e-6" damping="0"/>
        <geom type="cylinder" size="0.004 0.008" mass="0.02" contype="0" conaffinity="0"
              rgba="0.3 0.3 0.35 1"/>
      </default>
      <default class="roll">
        <!-- Axle along the steered frame's x (i_k): a positive rolling rate moves the wheel's
             bottom along +j_k, carrying the sheet with it (eqs 3-4 with erratum 1). -->
        <joint type="hinge" axis="1 0 0" armature="2e-6" damping="0"/>
      </default>
      <default class="wheel">
        <!-- A sphere: a point-like contact directly under the steering axis, so steering does
             not move the contact point. priority="2" makes the wheel's friction the contact's
             (set from the scenario); condim 3: sliding friction, no torsional resistance. -->
        <geom type="sphere" size="0.02" mass="0.03" condim="3" priority="2" friction="1 0 0"
              contype="1" conaffinity="4" rgba="0.15 0.15 0.15 1"/>
      </default>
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
          <site name="left_contact" pos="0 0 -0.02" size="0.002" rgba="1 0.2 0.2 1"/>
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
          <site name="right_contact" pos="0 0 -0.02" size="0.002" rgba="1 0.2 0.2 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Nip force: ctrl in N, negative pushes down; it carries the nip load less the
         assembly's weight, so it lifts for loads under ~1 N (range set by twin/mjcf.py). -->
    <motor name="left_nip_force" joint="left_carriage_joint" ctrlrange="-20 5"/>
    <motor name="right_nip_force" joint="right_carriage_joint" ctrlrange="-20 5"/>
    <!-- Rolling: a velocity servo on the commanded rolling rate (the integral of u1, u2).
         Gains are rescaled from the scenario's [actuation] section by twin/mjcf.py. -->
    <velocity name="left_drive" joint="left_roll_joint" kv="0.05"/>
    <velocity name="right_drive" joint="right_roll_joint" kv="0.05"/>
    <!-- Steering: a PD servo, position part and rate part, on the commanded angle and rate
         (integrals of u3, u4). -->
    <!-- Feedforward torques: the paper's input is an acceleration (J eta_dot = u, eq 14), so
         ctrl = I u with I the joint's effective inertia (computed at load time); the servos
         above only correct what the feedforward misses (the sheet's load, friction). -->
    <motor name="left_drive_torque" joint="left_roll_joint"/>
    <motor name="right_drive_torque" joint="right_roll_joint"/>
    <motor name="left_steer_torque" joint="left_steer_joint"/>
    <motor name="right_steer_torque" joint="right_steer_joint"/>
    <position name="left_steer" joint="left_steer_joint" kp="20"/>
    <velocity name="left_steer_rate" joint="left_steer_joint" kv="0.02"/>
    <position name="right_steer" joint="right_steer_joint" kp="20"/>
    <velocity name="right_steer_rate" joint="right_steer_joint" kv="0.02"/>
  </actuator>

  <sensor>
    <jointpos name="left_steer_pos" joint="left_steer_joint"/>
    <jointvel name="left_steer_vel" joint="left_steer_joint"/>
    <jointpos name="left_roll_pos" joint="left_roll_joint"/>
    <jointvel name="left_roll_vel" joint="left_roll_joint"/>
    <jointpos name="right_steer_pos" joint="right_steer_joint"/>
    <jointvel name="right_steer_vel" joint="right_steer_joint"/>
    <jointpos name="right_roll_pos" joint="right_roll_joint"/>
    <jointvel name="right_roll_vel" joint="right_roll_joint"/>
  </sensor>
</mujoco>
