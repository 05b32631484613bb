<!--
  The actuation of both joints, shared by leg.xml (the whole leg) and units.xml (the optimiser's units): compiler
  and solver options, element defaults, and per joint J the series spring J_sea, the parallel spring J_lps, the
  lock and follow equalities and the motor; the knee's hyperextension stop knee_stop. leg.xml's comment says what each element is.
-->
<mujoco model="mjleg-actuation">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81" solver="PGS" iterations="50" tolerance="1e-10"/>

  <default>
    <joint type="hinge" damping="0"/>
    <geom contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1"/>
    <default class="contact">
      <geom contype="1" conaffinity="1" group="3" rgba="0.9 0.3 0.2 0.4" margin="0.015"/>
    </default>
    <default class="rotor">
      <joint armature="1"/>
    </default>
    <default class="carriage">
      <joint armature="0.001"/>
    </default>
    <default class="tiny">
      <geom rgba="0.25 0.45 0.85 1"/>
    </default>
    <equality solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </default>

  <tendon>
    <fixed name="knee_sea" stiffness="1000" springlength="0">
      <joint joint="knee_rotor" coef="1"/>
      <joint joint="knee" coef="-1"/>
    </fixed>
    <fixed name="knee_lps" stiffness="0" springlength="-10 0">
      <joint joint="knee" coef="1"/>
      <joint joint="knee_carriage" coef="-1"/>
    </fixed>
    <fixed name="knee_stop" stiffness="0" springlength="0 10">
      <joint joint="knee" coef="1"/>
    </fixed>
    <fixed name="ankle_sea" stiffness="1000" springlength="0">
      <joint joint="ankle_rotor" coef="1"/>
      <joint joint="ankle" coef="-1"/>
    </fixed>
    <fixed name="ankle_lps" stiffness="0" springlength="-10 0">
      <joint joint="ankle" coef="1"/>
      <joint joint="ankle_carriage" coef="-1"/>
    </fixed>
  </tendon>

  <equality>
    <joint name="knee_lock" joint1="knee_carriage" polycoef="0 0 0 0 0" active="true"/>
    <joint name="knee_follow" joint1="knee_carriage" joint2="knee" polycoef="0 1 0 0 0" active="false"/>
    <joint name="ankle_lock" joint1="ankle_carriage" polycoef="0 0 0 0 0" active="true"/>
    <joint name="ankle_follow" joint1="ankle_carriage" joint2="ankle" polycoef="0 1 0 0 0" active="false"/>
  </equality>

  <actuator>
    <general name="knee_motor" joint="knee_rotor" gear="100" gainprm="1" biastype="affine" biasprm="0 0 0"/>
    <general name="ankle_motor" joint="ankle_rotor" gear="100" gainprm="1" biastype="affine" biasprm="0 0 0"/>
  </actuator>
</mujoco>
