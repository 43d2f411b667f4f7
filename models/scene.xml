<mujoco model="steerable_nips_scene">
  <!-- The mechanism (nips.xml, with its physics options) over a platen, with lights and
       cameras. The sheet is generated from the scenario's paper parameters and added by
       twin/plants/mujoco/mjcf.py. -->
  <include file="nips.xml"/>

  <compiler angle="radian" autolimits="true"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.82 0.84 0.86" rgb2="0.76 0.78 0.8"/>
    <material name="platen" texture="grid" texrepeat="10 10" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0 0.6" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <camera name="overview" pos="0 -0.45 0.35" xyaxes="1 0 0 0 0.6 0.8"/>
    <camera name="top" pos="0 0.05 0.6" xyaxes="1 0 0 0 1 0"/>
    <!-- The platen is frictionless: with sliding friction MuJoCo's soft contacts push the
         light sheet along the normal while it slides, so it hopped and lost the nips; the
         platen's drag is applied as a force instead ([contact] platen_drag). priority="1"
         makes its condim 1 (frictionless) win against the sheet's condim 3. -->
    <geom name="platen" type="plane" size="0.4 0.4 0.01" material="platen" condim="1"
          priority="1" friction="0 0 0" contype="1" conaffinity="2"/>
  </worldbody>
</mujoco>
