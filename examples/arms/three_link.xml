<!-- A minimal arm for robot = "mjcf": a pan joint, two pitch joints and a wrist pitch, ending in a finger rod
     and the site `tip` where pushplan puts its tip sphere. Angles in this file are radians: MJCF's default
     unit is degrees, and range="-3 3" read as degrees would leave the joints almost no motion. -->
<mujoco model="three_link">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base">
      <geom type="cylinder" size="0.06 0.05" pos="0 0 0.05" rgba="0.3 0.3 0.35 1"/>
      <body name="shoulder" pos="0 0 0.14">
        <joint name="pan" axis="0 0 1" range="-3 3"/>
        <geom type="sphere" size="0.045" mass="0.5" rgba="0.3 0.3 0.35 1"/>
        <body name="upper">
          <joint name="lift" axis="0 1 0" range="-0.5 2.5"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1.0" rgba="0.8 0.5 0.2 1"/>
          <body name="fore" pos="0.3 0 0">
            <joint name="elbow" axis="0 1 0" range="-2.5 2.5"/>
            <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.025" mass="0.6" rgba="0.8 0.5 0.2 1"/>
            <body name="hand" pos="0.25 0 0">
              <joint name="wrist" axis="0 1 0" range="-2.5 2.5"/>
              <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.005" mass="0.1" rgba="0.6 0.6 0.6 1"/>
              <site name="tip" pos="0.115 0 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
