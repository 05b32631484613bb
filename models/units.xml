<!--
  mjleg actuation units without the leg: what the optimiser's banks integrate.

  The prosthesis joints are prescribed (an applied force lands them on the gait every step), so the leg's
  segments never move the units: only the joints' angles enter, through the fixed tendons of actuation.xml. Here each joint's unit
  is one nearly massless body, static thigh as its parent, holding the joint's hinge (same armature and knee
  stop as leg.xml), its rotor and its spring carriage: one body per unit instead of the leg's five to seven,
  and a mass matrix whose only entries of weight are the armatures. A rollout gives the same forces as on the
  whole leg (tests/test_rollout.py). Element names are leg.xml's, so mjleg.sim.model indexes and designs both
  alike.
-->
<mujoco model="mjleg-actuation-units">
  <include file="actuation.xml"/>
  <!-- the static thigh merges into the world: it only groups a leg's units for attaching -->
  <compiler fusestatic="true"/>

  <worldbody>
    <body name="thigh">
      <body name="knee_unit">
        <joint name="knee" axis="0 1 0" armature="1e12"/>
        <joint name="knee_rotor" class="rotor" axis="0 1 0"/>
        <joint name="knee_carriage" class="carriage" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-13 1e-13 1e-13"/>
      </body>
      <body name="ankle_unit">
        <joint name="ankle" axis="0 -1 0" armature="1e12"/>
        <joint name="ankle_rotor" class="rotor" axis="0 -1 0"/>
        <joint name="ankle_carriage" class="carriage" axis="0 -1 0"/>
        <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-13 1e-13 1e-13"/>
      </body>
    </body>
  </worldbody>
</mujoco>
