<mujoco model="steerable_nips_scene">
<!-- The composed model of scenario 'paper' with its home keyframe, written by `twin model export paper FILE`. -->
  <!-- The mechanism (nips.xml, with its physics options) over a platen, with lights and
       cameras. The sheet is generated from the scenario's paper parameters and added by
       twin/plants/mujoco/mjcf.py. -->
  <compiler angle="radian"/>

  <option timestep="5e-05" tolerance="1e-10" cone="elliptic" jacobian="dense" iterations="50">
    <flag midphase="disable" island="disable"/>
  </option>

  <size nkey="1"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <default class="nip">
      <default class="carriage">
        <joint type="slide" range="-0.01 0.01" damping="5"/>
        <geom size="0.006 0.006 0.006" type="box" contype="0" conaffinity="0" mass="0.05" material="steel"/>
      </default>
      <default class="steer">
        <joint armature="2e-06" axis="0 0 -1"/>
        <geom size="0.004 0.008 0" type="cylinder" contype="0" conaffinity="0" mass="0.02" material="fork"/>
      </default>
      <default class="roll">
        <joint armature="2e-06" axis="1 0 0"/>
      </default>
      <default class="wheel">
        <geom size="0.02 0 0" conaffinity="4" priority="2" friction="1 0 0" mass="0.03" material="rubber"/>
        <site size="0.002 0.005 0.005" material="contact_mark"/>
      </default>
    </default>
    <default class="nip_force">
      <general ctrlrange="-20 5"/>
    </default>
    <default class="drive">
      <general input="vel" biastype="affine" gainprm="0.05" biasprm="0 0 -0.05"/>
    </default>
    <default class="steer_position">
      <general input="pos" biastype="affine" gainprm="20" biasprm="0 -20"/>
    </default>
    <default class="steer_rate">
      <general input="vel" biastype="affine" gainprm="0.02" biasprm="0 0 -0.02"/>
    </default>
    <default class="feedforward"/>
  </default>

  <asset>
    <texture type="2d" colorspace="auto" name="grid" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.76 0.78 0.8" width="256" height="256"/>
    <material name="steel" rgba="0.55 0.55 0.6 1"/>
    <material name="fork" rgba="0.3 0.3 0.35 1"/>
    <material name="rubber" rgba="0.15 0.15 0.15 1"/>
    <material name="contact_mark" rgba="1 0.2 0.2 1"/>
    <material name="platen" texture="grid" texrepeat="10 10"/>
  </asset>

  <worldbody>
    <geom name="platen" size="0.4 0.4 0.01" type="plane" conaffinity="2" condim="1" priority="1" friction="0 0 0" solref="0.0002" material="platen"/>
    <geom name="left_idler" size="0.005" pos="-0.1 0 -0.005" contype="0" conaffinity="4" condim="1" priority="2" friction="0 0 0" solref="0.0002" solimp="0.99 0.999 1e-05" rgba="0.6 0.6 0.6 1"/>
    <geom name="right_idler" size="0.005" pos="0.1 0 -0.005" contype="0" conaffinity="4" condim="1" priority="2" friction="0 0 0" solref="0.0002" solimp="0.99 0.999 1e-05" rgba="0.6 0.6 0.6 1"/>
    <camera name="overview" quat="0.894427 0.447214 0 0" pos="0 -0.45 0.35"/>
    <camera name="top" pos="0 0.05 0.6"/>
    <light name="top" pos="0 0 0.6" diffuse="0.8 0.8 0.8"/>
    <body name="left_carriage" childclass="nip" pos="-0.1 0 0.0201">
      <joint name="left_carriage_joint" class="carriage"/>
      <geom class="carriage" pos="0 0 0.03"/>
      <body name="left_fork">
        <joint name="left_steer_joint" class="steer"/>
        <geom class="steer" pos="0 0 0.025"/>
        <body name="left_wheel">
          <joint name="left_roll_joint" class="roll"/>
          <geom name="left_wheel" class="wheel" solref="0.0002" solimp="0.99 0.999 1e-05"/>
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
          <geom name="right_wheel" class="wheel" solref="0.0002" solimp="0.99 0.999 1e-05"/>
          <site name="right_contact" class="wheel" pos="0 0 -0.02"/>
        </body>
      </body>
    </body>
    <body name="sheet" pos="-0.126804 -0.172711 5e-05" quat="0.996195 0 0 0.0871557">
      <joint name="sheet_joint" type="free"/>
      <geom name="sheet_strip_0" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
      <geom name="sheet_support_0_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
      <geom name="sheet_support_0_1" size="5e-05" pos="0 -0.2099 0" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
      <geom name="sheet_support_0_2" size="5e-05" pos="0 0.2099 0" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
      <body name="sheet_1" pos="0.007425 0 0">
        <joint name="sheet_hinge_1" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
        <geom name="sheet_strip_1" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
        <geom name="sheet_support_1_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
        <body name="sheet_2" pos="0.007425 0 0">
          <joint name="sheet_hinge_2" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
          <geom name="sheet_strip_2" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
          <geom name="sheet_support_2_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
          <body name="sheet_3" pos="0.007425 0 0">
            <joint name="sheet_hinge_3" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
            <geom name="sheet_strip_3" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
            <geom name="sheet_support_3_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
            <body name="sheet_4" pos="0.007425 0 0">
              <joint name="sheet_hinge_4" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
              <geom name="sheet_strip_4" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
              <geom name="sheet_support_4_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
              <body name="sheet_5" pos="0.007425 0 0">
                <joint name="sheet_hinge_5" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                <geom name="sheet_strip_5" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                <geom name="sheet_support_5_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                <body name="sheet_6" pos="0.007425 0 0">
                  <joint name="sheet_hinge_6" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                  <geom name="sheet_strip_6" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                  <geom name="sheet_support_6_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                  <body name="sheet_7" pos="0.007425 0 0">
                    <joint name="sheet_hinge_7" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                    <geom name="sheet_strip_7" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                    <geom name="sheet_support_7_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                    <body name="sheet_8" pos="0.007425 0 3.62014e-06" quat="1 0 -0.00048756 0">
                      <joint name="sheet_hinge_8" stiffness="0.02072" ref="-0.000975121" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                      <geom name="sheet_strip_8" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                      <geom name="sheet_support_8_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                      <body name="sheet_9" pos="0.00742499 0 8.57814e-06" quat="0.999999 0 -0.00115531 0">
                        <joint name="sheet_hinge_9" stiffness="0.02072" ref="-0.00231061" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                        <geom name="sheet_strip_9" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                        <geom name="sheet_support_9_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                        <body name="sheet_10" pos="0.00742499 0 7.93645e-06" quat="0.999999 0 -0.00106888 0">
                          <joint name="sheet_hinge_10" stiffness="0.02072" ref="-0.00213777" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                          <geom name="sheet_strip_10" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                          <geom name="sheet_support_10_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                          <body name="sheet_11" pos="0.00742499 0 6.81216e-06" quat="1 0 -0.000917464 0">
                            <joint name="sheet_hinge_11" stiffness="0.02072" ref="-0.00183493" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                            <geom name="sheet_strip_11" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                            <geom name="sheet_support_11_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                            <body name="sheet_12" pos="0.007425 0 5.30745e-06" quat="1 0 -0.000714808 0">
                              <joint name="sheet_hinge_12" stiffness="0.02072" ref="-0.00142962" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                              <geom name="sheet_strip_12" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                              <geom name="sheet_support_12_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                              <body name="sheet_13" pos="0.007425 0 3.50631e-06" quat="1 0 -0.000472231 0">
                                <joint name="sheet_hinge_13" stiffness="0.02072" ref="-0.000944462" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                <geom name="sheet_strip_13" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                <geom name="sheet_support_13_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                <body name="sheet_14" pos="0.007425 0 1.50934e-06" quat="1 0 -0.000203278 0">
                                  <joint name="sheet_hinge_14" stiffness="0.02072" ref="-0.000406555" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                  <geom name="sheet_strip_14" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                  <geom name="sheet_support_14_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                  <body name="sheet_15" pos="0.007425 0 -5.7195e-07" quat="1 0 7.70303e-05 0">
                                    <joint name="sheet_hinge_15" stiffness="0.02072" ref="0.000154061" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                    <geom name="sheet_strip_15" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                    <geom name="sheet_support_15_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                    <body name="sheet_16" pos="0.007425 0 -2.62129e-06" quat="1 0 0.000353035 0">
                                      <joint name="sheet_hinge_16" stiffness="0.02072" ref="0.000706071" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                      <geom name="sheet_strip_16" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                      <geom name="sheet_support_16_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                      <body name="sheet_17" pos="0.007425 0 -4.52421e-06" quat="1 0 0.000609322 0">
                                        <joint name="sheet_hinge_17" stiffness="0.02072" ref="0.00121864" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                        <geom name="sheet_strip_17" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                        <geom name="sheet_support_17_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                        <body name="sheet_18" pos="0.00742499 0 -6.17445e-06" quat="1 0 0.000831576 0">
                                          <joint name="sheet_hinge_18" stiffness="0.02072" ref="0.00166315" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                          <geom name="sheet_strip_18" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                          <geom name="sheet_support_18_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                          <body name="sheet_19" pos="0.00742499 0 -7.47986e-06" quat="0.999999 0 0.00100739 0">
                                            <joint name="sheet_hinge_19" stiffness="0.02072" ref="0.00201478" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                            <geom name="sheet_strip_19" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                            <geom name="sheet_support_19_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                            <body name="sheet_20" pos="0.00742499 0 -8.36758e-06" quat="0.999999 0 0.00112695 0">
                                              <joint name="sheet_hinge_20" stiffness="0.02072" ref="0.00225389" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                              <geom name="sheet_strip_20" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                              <geom name="sheet_support_20_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                              <body name="sheet_21" pos="0.00742499 0 -8.78806e-06" quat="0.999999 0 0.00118358 0">
                                                <joint name="sheet_hinge_21" stiffness="0.02072" ref="0.00236716" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                <geom name="sheet_strip_21" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                <geom name="sheet_support_21_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                <body name="sheet_22" pos="0.00742499 0 -8.71785e-06" quat="0.999999 0 0.00117412 0">
                                                  <joint name="sheet_hinge_22" stiffness="0.02072" ref="0.00234825" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                  <geom name="sheet_strip_22" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                  <geom name="sheet_support_22_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                  <body name="sheet_23" pos="0.00742499 0 -8.16087e-06" quat="0.999999 0 0.00109911 0">
                                                    <joint name="sheet_hinge_23" stiffness="0.02072" ref="0.00219822" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                    <geom name="sheet_strip_23" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                    <geom name="sheet_support_23_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                    <body name="sheet_24" pos="0.00742499 0 -7.14819e-06" quat="1 0 0.000962719 0">
                                                      <joint name="sheet_hinge_24" stiffness="0.02072" ref="0.00192544" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                      <geom name="sheet_strip_24" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                      <geom name="sheet_support_24_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                      <body name="sheet_25" pos="0.007425 0 -5.73632e-06" quat="1 0 0.000772569 0">
                                                        <joint name="sheet_hinge_25" stiffness="0.02072" ref="0.00154514" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                        <geom name="sheet_strip_25" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                        <geom name="sheet_support_25_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                        <body name="sheet_26" pos="0.007425 0 -4.00409e-06" quat="1 0 0.000539272 0">
                                                          <joint name="sheet_hinge_26" stiffness="0.02072" ref="0.00107854" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                          <geom name="sheet_strip_26" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                          <geom name="sheet_support_26_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                          <body name="sheet_27" pos="0.007425 0 -2.04822e-06" quat="1 0 0.000275854 0">
                                                            <joint name="sheet_hinge_27" stiffness="0.02072" ref="0.000551709" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                            <geom name="sheet_strip_27" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                            <geom name="sheet_support_27_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                            <body name="sheet_28" pos="0.007425 0 2.20595e-08" quat="1 0 -2.97098e-06 0">
                                                              <joint name="sheet_hinge_28" stiffness="0.02072" ref="-5.94196e-06" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                              <geom name="sheet_strip_28" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                              <geom name="sheet_support_28_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                              <body name="sheet_29" pos="0.007425 0 2.09111e-06" quat="1 0 -0.00028163 0">
                                                                <joint name="sheet_hinge_29" stiffness="0.02072" ref="-0.000563261" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                <geom name="sheet_strip_29" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                <geom name="sheet_support_29_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                <body name="sheet_30" pos="0.007425 0 4.04335e-06" quat="1 0 -0.000544559 0">
                                                                  <joint name="sheet_hinge_30" stiffness="0.02072" ref="-0.00108912" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                  <geom name="sheet_strip_30" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                  <geom name="sheet_support_30_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                  <body name="sheet_31" pos="0.007425 0 5.76976e-06" quat="1 0 -0.000777072 0">
                                                                    <joint name="sheet_hinge_31" stiffness="0.02072" ref="-0.00155414" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                    <geom name="sheet_strip_31" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                    <geom name="sheet_support_31_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                    <body name="sheet_32" pos="0.00742499 0 7.17394e-06" quat="1 0 -0.000966187 0">
                                                                      <joint name="sheet_hinge_32" stiffness="0.02072" ref="-0.00193237" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                      <geom name="sheet_strip_32" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                      <geom name="sheet_support_32_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                      <body name="sheet_33" pos="0.00742499 0 8.1775e-06" quat="0.999999 0 -0.00110135 0">
                                                                        <joint name="sheet_hinge_33" stiffness="0.02072" ref="-0.00220269" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                        <geom name="sheet_strip_33" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                        <geom name="sheet_support_33_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                        <body name="sheet_34" pos="0.00742499 0 8.08893e-06" quat="0.999999 0 -0.00108942 0">
                                                                          <joint name="sheet_hinge_34" stiffness="0.02072" ref="-0.00217884" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                          <geom name="sheet_strip_34" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                          <geom name="sheet_support_34_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                          <body name="sheet_35" pos="0.007425 0 1.7063e-06" quat="1 0 -0.000229805 0">
                                                                            <joint name="sheet_hinge_35" stiffness="0.02072" ref="-0.000459609" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                            <geom name="sheet_strip_35" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                            <geom name="sheet_support_35_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                            <body name="sheet_36" pos="0.007425 0 0">
                                                                              <joint name="sheet_hinge_36" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                              <geom name="sheet_strip_36" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                              <geom name="sheet_support_36_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                              <body name="sheet_37" pos="0.007425 0 0">
                                                                                <joint name="sheet_hinge_37" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                                <geom name="sheet_strip_37" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                                <geom name="sheet_support_37_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                                <body name="sheet_38" pos="0.007425 0 0">
                                                                                  <joint name="sheet_hinge_38" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                                  <geom name="sheet_strip_38" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                                  <geom name="sheet_support_38_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                                  <body name="sheet_39" pos="0.007425 0 0">
                                                                                    <joint name="sheet_hinge_39" stiffness="0.02072" armature="3.4385e-09" damping="2.072e-05" pos="-0.0037125 0 0" axis="0 1 0"/>
                                                                                    <geom name="sheet_strip_39" size="0.0037125 0.21 5e-05" type="box" contype="4" conaffinity="0" friction="1 0 0" rgba="0.96 0.96 0.92 1" density="800"/>
                                                                                    <geom name="sheet_support_39_0" size="5e-05" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                                    <geom name="sheet_support_39_1" size="5e-05" pos="0 -0.2099 0" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                                    <geom name="sheet_support_39_2" size="5e-05" pos="0 0.2099 0" contype="2" conaffinity="0" condim="1" group="3" mass="0"/>
                                                                                  </body>
                                                                                </body>
                                                                              </body>
                                                                            </body>
                                                                          </body>
                                                                        </body>
                                                                      </body>
                                                                    </body>
                                                                  </body>
                                                                </body>
                                                              </body>
                                                            </body>
                                                          </body>
                                                        </body>
                                                      </body>
                                                    </body>
                                                  </body>
                                                </body>
                                              </body>
                                            </body>
                                          </body>
                                        </body>
                                      </body>
                                    </body>
                                  </body>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="left_nip_force" class="nip_force" joint="left_carriage_joint" ctrlrange="-25 5"/>
    <general name="right_nip_force" class="nip_force" joint="right_carriage_joint" ctrlrange="-25 5"/>
    <general name="left_drive" class="drive" joint="left_roll_joint"/>
    <general name="right_drive" class="drive" joint="right_roll_joint"/>
    <general name="left_drive_torque" class="feedforward" joint="left_roll_joint"/>
    <general name="right_drive_torque" class="feedforward" joint="right_roll_joint"/>
    <general name="left_steer_torque" class="feedforward" joint="left_steer_joint"/>
    <general name="right_steer_torque" class="feedforward" joint="right_steer_joint"/>
    <general name="left_steer" class="steer_position" joint="left_steer_joint"/>
    <general name="left_steer_rate" class="steer_rate" joint="left_steer_joint"/>
    <general name="right_steer" class="steer_position" joint="right_steer_joint"/>
    <general name="right_steer_rate" class="steer_rate" joint="right_steer_joint"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="-1.05026e-06 0.03809 -4.56192e-07 -1.06179e-06 -0.03809 4.48486e-07 -0.126804 -0.172711 5.12728e-05 0.996195 -1.33587e-05 0.00011742 0.0871558 -0.000172811 -7.99216e-05 2.98155e-05 -2.49054e-05 2.21142e-05 -2.05406e-05 -6.88461e-05 0.000249919 -0.000340811 0.000243062 -5.49028e-05 -3.77726e-05 -9.86718e-05 0.000380563 -0.000527016 -0.00401898 -0.00631873 -0.0046695 0.000126278 0.0057369 0.0094351 0.00942346 0.00570811 9.55731e-05 -0.0046859 -0.0063122 -0.00399309 -0.000523517 0.000371149 -7.64595e-05 -6.74308e-05 -7.4187e-05 0.000364158 -0.000528803 0.000413 -0.000140761 3.90738e-06 -6.46058e-05 -0.000167706" qvel="0 0 25 0 0 25 0 0.5 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0" ctrl="-1.019 -1.019 25 25 0 0 0 0 0.03809 0 -0.03809 0"/>
  </keyframe>
</mujoco>
