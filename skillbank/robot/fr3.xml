<!--
  Franka Research 3 for simulated kinesthetic teaching. Authored for skillbank from the
  published modified-DH kinematics (Franka FCI docs), the franka_description URDF joint
  limits, link masses and centres of mass, and joint friction identified on the real arm.
  Each child body sits at (a, -d sin(alpha), d cos(alpha)) rotated by alpha about x; every
  hinge turns about its local z. Link inertias are approximated as solid cylinders
  (r = 6 cm, l = 20 cm): the data is what matters here, not the looks. Geoms are
  primitive capsules with collisions off.

  The person teaching is a virtual hand: three position actuators on the TCP site,
  relative to the world-aligned site hand_ref, form a force-capped Cartesian
  spring-damper (K 1500 N/m, D 80 N s/m, |F| <= 50 N per axis); three weak rotational ones
  hold the grip orientation relative to grip_ref. The seven joint motors carry the
  gravity compensation (actuatorgravcomp needs actuators) and the torque limits.
-->
<mujoco model="fr3_kinesthetic">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast">
    <flag contact="disable"/>
  </option>

  <default>
    <joint axis="0 0 1" solreflimit="0.005 1" damping="0.21" armature="0.195" frictionloss="1.137" actuatorgravcomp="true"/>
    <geom type="capsule" size="0.045" contype="0" conaffinity="0" rgba="0.92 0.92 0.92 1"/>
    <default class="wrist">
      <joint armature="0.074"/>
    </default>
    <site size="0.01" rgba="1 0.3 0.1 1"/>
  </default>

  <worldbody>
    <site name="hand_ref" pos="0 0 0"/>
    <site name="grip_ref" pos="0 0 0" quat="0 1 0 0"/>
    <light pos="0 0 2.5" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="1.5 1.5 0.01" rgba="0.35 0.4 0.45 1"/>

    <body name="fr3_link0" gravcomp="1">
      <inertial pos="-0.0172 0.0004 0.0745" mass="2.3966" diaginertia="0.0101 0.0101 0.0043"/>
      <geom type="cylinder" size="0.09 0.07" pos="0 0 0.07"/>

      <body name="fr3_link1" pos="0 0 0.333" gravcomp="1">
        <inertial pos="0 -0.0181 -0.0386" mass="2.9275" diaginertia="0.0124 0.0124 0.0053"/>
        <joint name="fr3_joint1" range="-2.7437 2.7437" actuatorfrcrange="-87 87"/>
        <geom fromto="0 0 -0.2 0 0 0"/>

        <body name="fr3_link2" pos="0 0 0" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
          <inertial pos="0.0032 -0.0743 0.0088" mass="2.9355" diaginertia="0.0124 0.0124 0.0053"/>
          <joint name="fr3_joint2" range="-1.7837 1.7837" actuatorfrcrange="-87 87"/>
          <geom fromto="0 0 0 0 -0.316 0"/>

          <body name="fr3_link3" pos="0 -0.316 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
            <inertial pos="0.0407 -0.0048 -0.0290" mass="2.2449" diaginertia="0.0095 0.0095 0.0040"/>
            <joint name="fr3_joint3" range="-2.9007 2.9007" actuatorfrcrange="-87 87"/>
            <geom fromto="0 0 -0.1 0.0825 0 0"/>

            <body name="fr3_link4" pos="0.0825 0 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
              <inertial pos="-0.0459 0.0630 -0.0085" mass="2.6156" diaginertia="0.0111 0.0111 0.0047"/>
              <joint name="fr3_joint4" range="-3.0421 -0.1518" actuatorfrcrange="-87 87"/>
              <geom fromto="0 0 0 -0.0825 0.384 0"/>

              <body name="fr3_link5" pos="-0.0825 0.384 0" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
                <inertial pos="-0.0016 0.0293 -0.0973" mass="2.3271" diaginertia="0.0099 0.0099 0.0042"/>
                <joint name="fr3_joint5" class="wrist" range="-2.8065 2.8065" actuatorfrcrange="-12 12" frictionloss="0.763"/>
                <geom fromto="0 0 -0.22 0 0 0" size="0.04"/>

                <body name="fr3_link6" pos="0 0 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                  <inertial pos="0.0597 -0.0410 -0.0102" mass="1.8170" diaginertia="0.0077 0.0077 0.0033"/>
                  <joint name="fr3_joint6" class="wrist" range="0.5445 4.5169" actuatorfrcrange="-12 12" frictionloss="0.44"/>
                  <geom fromto="0 0 0 0.088 0 0" size="0.04"/>

                  <body name="fr3_link7" pos="0.088 0 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                    <inertial pos="0.0045 0.0086 -0.0162" mass="0.6271" diaginertia="0.0027 0.0027 0.0011"/>
                    <joint name="fr3_joint7" class="wrist" range="-3.0159 3.0159" actuatorfrcrange="-12 12" frictionloss="0.248"/>
                    <geom fromto="0 0 -0.03 0 0 0.107" size="0.035"/>

                    <body name="fr3_hand" pos="0 0 0.107" quat="0.92387953 0 0 -0.38268343" gravcomp="1">
                      <inertial pos="-0.01 0 0.03" mass="0.73" diaginertia="0.001 0.0025 0.0017"/>
                      <geom type="box" size="0.02 0.1 0.03" pos="0 0 0.03"/>
                      <geom fromto="0 0.03 0.06 0 0.01 0.1034" size="0.008"/>
                      <geom fromto="0 -0.03 0.06 0 -0.01 0.1034" size="0.008"/>
                      <site name="fr3_hand_tcp" pos="0 0 0.1034"/>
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
    <motor name="fr3_joint1_motor" joint="fr3_joint1" ctrlrange="-87 87"/>
    <motor name="fr3_joint2_motor" joint="fr3_joint2" ctrlrange="-87 87"/>
    <motor name="fr3_joint3_motor" joint="fr3_joint3" ctrlrange="-87 87"/>
    <motor name="fr3_joint4_motor" joint="fr3_joint4" ctrlrange="-87 87"/>
    <motor name="fr3_joint5_motor" joint="fr3_joint5" ctrlrange="-12 12"/>
    <motor name="fr3_joint6_motor" joint="fr3_joint6" ctrlrange="-12 12"/>
    <motor name="fr3_joint7_motor" joint="fr3_joint7" ctrlrange="-12 12"/>
    <position name="hand_x" site="fr3_hand_tcp" refsite="hand_ref" gear="1 0 0 0 0 0" kp="1500" kv="80" forcerange="-50 50" ctrlrange="-2 2"/>
    <position name="hand_y" site="fr3_hand_tcp" refsite="hand_ref" gear="0 1 0 0 0 0" kp="1500" kv="80" forcerange="-50 50" ctrlrange="-2 2"/>
    <position name="hand_z" site="fr3_hand_tcp" refsite="hand_ref" gear="0 0 1 0 0 0" kp="1500" kv="80" forcerange="-50 50" ctrlrange="-2 2"/>
    <position name="grip_rx" site="fr3_hand_tcp" refsite="grip_ref" gear="0 0 0 1 0 0" kp="8" kv="0.4" forcerange="-4 4" ctrlrange="-1 1"/>
    <position name="grip_ry" site="fr3_hand_tcp" refsite="grip_ref" gear="0 0 0 0 1 0" kp="8" kv="0.4" forcerange="-4 4" ctrlrange="-1 1"/>
    <position name="grip_rz" site="fr3_hand_tcp" refsite="grip_ref" gear="0 0 0 0 0 1" kp="8" kv="0.4" forcerange="-4 4" ctrlrange="-1 1"/>
  </actuator>

  <sensor>
    <framepos name="tcp_pos" objtype="site" objname="fr3_hand_tcp"/>
    <framequat name="tcp_quat" objtype="site" objname="fr3_hand_tcp"/>
    <jointpos name="q1" joint="fr3_joint1"/>
    <jointpos name="q2" joint="fr3_joint2"/>
    <jointpos name="q3" joint="fr3_joint3"/>
    <jointpos name="q4" joint="fr3_joint4"/>
    <jointpos name="q5" joint="fr3_joint5"/>
    <jointpos name="q6" joint="fr3_joint6"/>
    <jointpos name="q7" joint="fr3_joint7"/>
    <jointvel name="dq1" joint="fr3_joint1"/>
    <jointvel name="dq2" joint="fr3_joint2"/>
    <jointvel name="dq3" joint="fr3_joint3"/>
    <jointvel name="dq4" joint="fr3_joint4"/>
    <jointvel name="dq5" joint="fr3_joint5"/>
    <jointvel name="dq6" joint="fr3_joint6"/>
    <jointvel name="dq7" joint="fr3_joint7"/>
    <jointactuatorfrc name="tau1" joint="fr3_joint1"/>
    <jointactuatorfrc name="tau2" joint="fr3_joint2"/>
    <jointactuatorfrc name="tau3" joint="fr3_joint3"/>
    <jointactuatorfrc name="tau4" joint="fr3_joint4"/>
    <jointactuatorfrc name="tau5" joint="fr3_joint5"/>
    <jointactuatorfrc name="tau6" joint="fr3_joint6"/>
    <jointactuatorfrc name="tau7" joint="fr3_joint7"/>
    <actuatorfrc name="f_x" actuator="hand_x"/>
    <actuatorfrc name="f_y" actuator="hand_y"/>
    <actuatorfrc name="f_z" actuator="hand_z"/>
    <actuatorfrc name="m_x" actuator="grip_rx"/>
    <actuatorfrc name="m_y" actuator="grip_ry"/>
    <actuatorfrc name="m_z" actuator="grip_rz"/>
  </sensor>
</mujoco>
