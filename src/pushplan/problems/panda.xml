<!-- The built-in Panda (pushplan.robots.panda.panda_spec) written out with MjSpec.to_xml: an arm as an MJCF file gives it. -->
<mujoco model="panda">
  <compiler angle="radian"/>

  <worldbody>
    <body name="panda_link0">
      <geom name="panda_link0" size="0.09 0.07" pos="0 0 0.07" type="cylinder"/>
      <body name="panda_link1" pos="0 0 0.333">
        <inertial pos="0 0 -0.1" mass="4.97" diaginertia="0.02485 0.02485 0.02485"/>
        <joint name="panda_j1" range="-2.8973 2.8973" actuatorfrcrange="-87 87" armature="0.01" limited="true" actuatorfrclimited="true"/>
        <geom name="panda_link1_0" size="0.06 0.08" pos="0 0 -0.1" type="capsule" rgba="0.9 0.9 0.92 1"/>
        <body name="panda_link2">
          <inertial pos="0 0 0.158" mass="0.647" diaginertia="0.003235 0.003235 0.003235"/>
          <joint name="panda_j2" range="-1.7628 1.7628" actuatorfrcrange="-87 87" armature="0.01" axis="0 1 0" limited="true" actuatorfrclimited="true"/>
          <geom name="panda_link2_0" size="0.06 0.1" pos="0 0 0.158" type="capsule" rgba="0.9 0.9 0.92 1"/>
          <body name="panda_link3" pos="0 0 0.316">
            <inertial pos="0.0825 0 0" mass="3.23" diaginertia="0.01615 0.01615 0.01615"/>
            <joint name="panda_j3" range="-2.8973 2.8973" actuatorfrcrange="-87 87" armature="0.01" limited="true" actuatorfrclimited="true"/>
            <geom name="panda_link3_0" size="0.06" pos="0.0825 0 0" rgba="0.9 0.9 0.92 1"/>
            <body name="panda_link4" pos="0.0825 0 0">
              <inertial pos="0 0 0" mass="3.59" diaginertia="0.01795 0.01795 0.01795"/>
              <joint name="panda_j4" range="-3.0718 -0.0698" actuatorfrcrange="-87 87" armature="0.01" axis="0 -1 0" limited="true" actuatorfrclimited="true"/>
              <geom name="panda_link4_0" size="0.055" rgba="0.9 0.9 0.92 1"/>
              <geom name="panda_link4_1" size="0.05 0.12" pos="-0.0825 0 0.192" type="capsule" rgba="0.9 0.9 0.92 1"/>
              <body name="panda_link5" pos="-0.0825 0 0.384">
                <inertial pos="0 0 0" mass="1.23" diaginertia="0.00615 0.00615 0.00615"/>
                <joint name="panda_j5" range="-2.8973 2.8973" actuatorfrcrange="-12 12" armature="0.01" limited="true" actuatorfrclimited="true"/>
                <geom name="panda_link5_0" size="0.05" rgba="0.9 0.9 0.92 1"/>
                <body name="panda_link6">
                  <inertial pos="0.088 0 0" mass="1.67" diaginertia="0.00835 0.00835 0.00835"/>
                  <joint name="panda_j6" range="-0.0175 3.7525" actuatorfrcrange="-12 12" armature="0.01" axis="0 -1 0" limited="true" actuatorfrclimited="true"/>
                  <geom name="panda_link6_0" size="0.05" pos="0.088 0 0" rgba="0.9 0.9 0.92 1"/>
                  <body name="panda_link7" pos="0.088 0 0">
                    <inertial pos="0 0 -0.03" mass="0.736" diaginertia="0.00368 0.00368 0.00368"/>
                    <joint name="panda_j7" range="-2.8973 2.8973" actuatorfrcrange="-12 12" armature="0.01" axis="0 0 -1" limited="true" actuatorfrclimited="true"/>
                    <geom name="panda_link7_0" size="0.04 0.03" pos="0 0 -0.03" type="capsule" rgba="0.25 0.26 0.3 1"/>
                    <geom name="finger_rod" size="0.0025 0.0425" pos="0 0 -0.1495" type="capsule" rgba="0.3 0.3 0.3 1"/>
                    <site name="fingertip" pos="0 0 -0.207"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
