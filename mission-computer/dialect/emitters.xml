<?xml version="1.0"?>
<!-- The mission's own MAVLink dialect: the common set plus the emitter report of the UAVs'
     radar-warning receivers (docs/spec.md section 9). The Rust types are generated from this
     file by the mavlink crate's generator (mavlink-bindgen, mission-computer/build.rs); pymavlink
     reads the same file through mavgen (tools/test/test_emitter_dialect.py). The three included
     files are the mavlink crate's own copies (mavlink 0.21), so the common messages and their
     CRC-extra bytes are the ones the rest of the link uses. -->
<mavlink>
  <include>common.xml</include>
  <enums>
    <enum name="EMITTER_KIND">
      <description>What kind of emitter a receiver identified.</description>
      <entry value="0" name="EMITTER_KIND_RADAR">
        <description>A search radar: it detects, it does not fire.</description>
      </entry>
      <entry value="1" name="EMITTER_KIND_SAM">
        <description>The SAM site's fire-control radar: the mission's target.</description>
      </entry>
    </enum>
    <enum name="EMITTER_STATE">
      <description>Whether the emitter is radiating.</description>
      <entry value="0" name="EMITTER_STATE_ACTIVE">
        <description>Radiating: heard now.</description>
      </entry>
      <entry value="1" name="EMITTER_STATE_INACTIVE">
        <description>Switched off: no longer heard where it was reported.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <!-- 59500: outside every block allocated in the MAVLink repository's all.xml (common
         300-10000, ardupilotmega 11000-11999, icarous 42000-42999, storm32 60000-60049, ...). -->
    <message id="59500" name="EMITTER_REPORT">
      <description>One report of a UAV's radar-warning receiver: an emitter first heard, heard again closer, moved, or switched off. The position is in the mission's local frame (metres north and east of the map origin, the frame of LOCAL_POSITION_NED).</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Timestamp (time since the reporting vehicle's boot).</field>
      <field type="float" name="north" units="m">Estimated emitter position, north of the map origin.</field>
      <field type="float" name="east" units="m">Estimated emitter position, east of the map origin.</field>
      <field type="float" name="radius" units="m">Nominal threat radius of the identified emitter type.</field>
      <field type="float" name="position_error" units="m">Largest error of the estimated position.</field>
      <field type="uint8_t" name="emitter_id">The emitter's id: its index in the mission's threat list, briefed threats first in briefing order (0 is the SAM site).</field>
      <field type="uint8_t" name="kind" enum="EMITTER_KIND">What the receiver identified.</field>
      <field type="uint8_t" name="state" enum="EMITTER_STATE">Radiating or switched off.</field>
    </message>
  </messages>
</mavlink>
