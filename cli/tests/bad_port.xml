<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Bad" guid="{00000000-0000-0000-0000-000000000001}" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="Bad"/>
  <VendorAnnotations>
    <Tool name="proper">
      <Energy version="1">
        <Port name="shaft" domain="rotational" effort="torque" flow="sped" input="effort"/>
      </Energy>
    </Tool>
  </VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="torque" valueReference="0" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="speed" valueReference="1" causality="output" variability="continuous" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
