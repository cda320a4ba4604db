<?xml version="1.0" encoding="UTF-8"?>
<!-- The skyhook controller in C (skyhook_controller.c): the variables of the Python example
     examples/skyhook/skyhook_controller.py, with the same value references, plus units. The
     value references are the enum in skyhook_controller.c and the guid its MODEL_GUID (build.py
     checks the guid); tests/test_example_c.py checks the variables against the Python FMU's. -->
<fmiModelDescription fmiVersion="2.0" modelName="SkyhookControllerC"
                     guid="{182a914f-6a4b-4d29-83ac-9af56de11152}"
                     description="Skyhook active suspension: f_act = -c_sky * body-corner vertical velocity (in C)"
                     author="iwm-cosim example" version="0.1.0" license="MIT"
                     generationTool="hand-written (examples/skyhook_c)"
                     variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="SkyhookControllerC" needsExecutionTool="false"
                canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"
                maxOutputDerivativeOrder="0" canRunAsynchronuously="false"
                canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"
                canGetAndSetFMUstate="true" canSerializeFMUstate="true"
                providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N.s/m">
      <BaseUnit kg="1" s="-1"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors: unknown value references, calls out of order, bad arguments"/>
  </LogCategories>
  <ModelVariables>
    <ScalarVariable name="c_sky" valueReference="0" description="Skyhook damping coefficient [N.s/m]"
                    causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.s/m" start="1500.0"/>
    </ScalarVariable>
    <ScalarVariable name="u_max" valueReference="1" description="Actuator force limit [N]"
                    causality="parameter" variability="fixed" initial="exact">
      <Real unit="N" start="2000.0"/>
    </ScalarVariable>
    <ScalarVariable name="a" valueReference="2" description="Distance from the centre of gravity to the front axle [m] (Table A3)"
                    causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.795"/>
    </ScalarVariable>
    <ScalarVariable name="b" valueReference="3" description="Distance from the centre of gravity to the rear axle [m] (Table A3)"
                    causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.975"/>
    </ScalarVariable>
    <ScalarVariable name="track_front" valueReference="4" description="Front track width [m] (Table A3)"
                    causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="1.33"/>
    </ScalarVariable>
    <ScalarVariable name="track_rear" valueReference="5" description="Rear track width [m] (Table A3)"
                    causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="1.33"/>
    </ScalarVariable>
    <ScalarVariable name="zc" valueReference="6" description="input zc"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzc" valueReference="7" description="input vzc"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="pitch" valueReference="8" description="input pitch"
                    causality="input" variability="continuous">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="pitch_rate" valueReference="9" description="input pitch_rate"
                    causality="input" variability="continuous">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="roll" valueReference="10" description="input roll"
                    causality="input" variability="continuous">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="roll_rate" valueReference="11" description="input roll_rate"
                    causality="input" variability="continuous">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="ax" valueReference="12" description="input ax"
                    causality="input" variability="continuous">
      <Real unit="m/s2" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="ay" valueReference="13" description="input ay"
                    causality="input" variability="continuous">
      <Real unit="m/s2" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zs_fl" valueReference="14" description="input zs_fl"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzs_fl" valueReference="15" description="input vzs_fl"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zr_fl" valueReference="16" description="input zr_fl"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzr_fl" valueReference="17" description="input vzr_fl"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zg_fl" valueReference="18" description="input zg_fl"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="f_uef_fl" valueReference="19" description="input f_uef_fl"
                    causality="input" variability="continuous">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zs_fr" valueReference="20" description="input zs_fr"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzs_fr" valueReference="21" description="input vzs_fr"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zr_fr" valueReference="22" description="input zr_fr"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzr_fr" valueReference="23" description="input vzr_fr"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zg_fr" valueReference="24" description="input zg_fr"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="f_uef_fr" valueReference="25" description="input f_uef_fr"
                    causality="input" variability="continuous">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zs_rl" valueReference="26" description="input zs_rl"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzs_rl" valueReference="27" description="input vzs_rl"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zr_rl" valueReference="28" description="input zr_rl"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzr_rl" valueReference="29" description="input vzr_rl"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zg_rl" valueReference="30" description="input zg_rl"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="f_uef_rl" valueReference="31" description="input f_uef_rl"
                    causality="input" variability="continuous">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zs_rr" valueReference="32" description="input zs_rr"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzs_rr" valueReference="33" description="input vzs_rr"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zr_rr" valueReference="34" description="input zr_rr"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="vzr_rr" valueReference="35" description="input vzr_rr"
                    causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="zg_rr" valueReference="36" description="input zg_rr"
                    causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="f_uef_rr" valueReference="37" description="input f_uef_rr"
                    causality="input" variability="continuous">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="f_act_fl" valueReference="38" description="Active force at corner fl [N], positive pushes the body up"
                    causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="f_act_fr" valueReference="39" description="Active force at corner fr [N], positive pushes the body up"
                    causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="f_act_rl" valueReference="40" description="Active force at corner rl [N], positive pushes the body up"
                    causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="f_act_rr" valueReference="41" description="Active force at corner rr [N], positive pushes the body up"
                    causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
  </ModelVariables>
  <!-- The forces are computed in fmi2DoStep from the inputs at the start of the step and held:
       at a communication point they depend on no input set there (no direct feedthrough), and
       before the first step they are 0. Indices count from 1: f_act_fl is variable 39. -->
  <ModelStructure>
    <Outputs>
      <Unknown index="39" dependencies=""/>
      <Unknown index="40" dependencies=""/>
      <Unknown index="41" dependencies=""/>
      <Unknown index="42" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="39" dependencies=""/>
      <Unknown index="40" dependencies=""/>
      <Unknown index="41" dependencies=""/>
      <Unknown index="42" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
