<!--
  mjleg transfemoral prosthesis: thigh/socket, knee, shank/pylon, ankle, foot, and one actuation unit per joint.

  Frames: MuJoCo x forward, z up, y to the subject's left; the sagittal plane is x-z. Seen from the subject's
  right, counter-clockwise is a rotation about -y. Knee flexion is a rotation about +y (the shank swings back),
  ankle dorsiflexion about -y (the toes rise), so joint angles follow Winter's signs.

  Placeholders: the geometry (mesh vertices), segment masses and inertias, spring stiffnesses, dead bands,
  armatures, gear ratios, controller gains and the knee-stop stiffness are written by mjleg.model at load time
  through mujoco.MjSpec and the model arrays. Nothing here is templated as text.

  Per joint J in {knee, ankle}:
    J            the prosthesis joint; its trajectory is prescribed from the gait by an applied force that lands
                 it on the gait's angle at every step. Its armature (1e12 kg m^2) swamps the segments' pose-
                 dependent inertia and the springs' reaction, so the prescription does not depend on the pose;
                 rotor and carriage bodies are 1e-9 kg points (units.xml matches this leg's forces).
    J_rotor      motor rotor, in joint-side coordinates q_m = theta_mot / N_red (armature = I_mot N_red^2).
    J_carriage   parallel-spring anchor (carriage of the overcenter lock).
    J_sea        fixed tendon q_m - q_J with stiffness K_s: the series spring, tau_ss = K_s (q_m - q_J).
    J_lps        fixed tendon q_J - q_carriage with stiffness K_p and a one-sided dead band: the parallel spring
                 is slack below the slack length and pulls back (tau_ps < 0) beyond it. While the lock is
                 free the slack length is set beyond the joint's range (the sliding carriage transmits nothing).
    J_lock       joint equality q_carriage = anchor (re-anchored before activation).
    J_follow     joint equality q_carriage = q_J: the free (or armed) carriage follows the joint, as the
                 overcenter linkage makes it (its reaction on the joint is the carriage's ~1e-3 kg m^2 inertia,
                 swamped by the joint's armature).
    knee_stop    fixed tendon q_knee with stiffness K_p2 and the dead band [limit angle, 10 rad]: the knee's
                 hyperextension stop, tau_limit = K_p2 (theta_limit - q_knee) below the limit angle, else 0.
    J_motor      motor torque on the rotor through gear N_red; force = ctrl - kp theta_mot - kd omega_mot.
-->
<mujoco model="mjleg-transfemoral-leg">
  <include file="actuation.xml"/>

  <asset>
    <mesh name="socket"/>
    <mesh name="pylon"/>
    <mesh name="knee_housing"/>
    <mesh name="ankle_housing"/>
    <mesh name="foot_shell"/>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.82 0.82 0.82" rgb2="0.7 0.7 0.7"/>
    <material name="floor" texture="grid" texrepeat="20 20"/>
  </asset>

  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1" diffuse="0.8 0.8 0.8"/>
    <geom name="floor" type="plane" size="50 2 0.1" material="floor" contype="1" conaffinity="1" group="0"/>

    <!-- Thigh/socket: a mocap body posed from the gait (hip position and thigh angle). -->
    <body name="thigh" mocap="true" pos="0 0 0.8">
      <inertial pos="0 0 -0.1" mass="1" fullinertia="0.01 0.01 0.001 0 0 0"/>
      <geom name="socket" type="mesh" mesh="socket" rgba="0.85 0.75 0.65 1"/>
      <site name="hip" pos="0 0 0" size="0.01"/>

      <body name="shank" pos="0 0 -0.3139">
        <joint name="knee" axis="0 1 0" armature="1e12"/>
        <inertial pos="0 0 -0.2" mass="1" fullinertia="0.01 0.01 0.001 0 0 0"/>
        <geom name="pylon" type="mesh" mesh="pylon"/>
        <geom name="knee_housing" type="mesh" mesh="knee_housing" rgba="0.3 0.3 0.35 1"/>
        <geom name="ankle_housing" type="mesh" mesh="ankle_housing" rgba="0.3 0.3 0.35 1"/>

        <body name="knee_rotor" pos="0.045 0 -0.12">
          <joint name="knee_rotor" class="rotor" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-13 1e-13 1e-13"/>
          <geom name="knee_rotor_mark" class="tiny" type="box" size="0.012 0.004 0.002" pos="0.012 -0.045 0"/>
        </body>
        <body name="knee_carriage" pos="-0.04 0 -0.05">
          <joint name="knee_carriage" class="carriage" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-13 1e-13 1e-13"/>
          <geom name="knee_carriage_arm" class="tiny" type="capsule" fromto="0 -0.05 0 0 -0.05 0.09" size="0.006"/>
        </body>
        <body name="ankle_rotor" pos="0.045 0 -0.25">
          <joint name="ankle_rotor" class="rotor" axis="0 -1 0"/>
          <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-13 1e-13 1e-13"/>
          <geom name="ankle_rotor_mark" class="tiny" type="box" size="0.012 0.004 0.002" pos="0.012 -0.045 0"/>
        </body>
        <body name="ankle_carriage" pos="-0.04 0 -0.36">
          <joint name="ankle_carriage" class="carriage" axis="0 -1 0"/>
          <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-13 1e-13 1e-13"/>
          <geom name="ankle_carriage_arm" class="tiny" type="capsule" fromto="0 -0.05 0 0 -0.05 -0.05" size="0.006"/>
        </body>

        <body name="foot" pos="0 0 -0.4185">
          <joint name="ankle" axis="0 -1 0" armature="1e12"/>
          <inertial pos="0.05 0 -0.05" mass="1" fullinertia="0.001 0.003 0.003 0 0 0"/>
          <geom name="foot_shell" type="mesh" mesh="foot_shell" rgba="0.55 0.55 0.6 1"/>
          <geom name="heel" class="contact" type="sphere" size="0.030" pos="-0.0491 0 -0.0553"/>
          <geom name="toe" class="contact" type="sphere" size="0.020" pos="0.1723 0 -0.0342"/>
          <geom name="forefoot" class="contact" type="sphere" size="0.030" pos="0.1065 0 -0.057"/>
          <site name="ankle" pos="0 0 0" size="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>

</mujoco>
