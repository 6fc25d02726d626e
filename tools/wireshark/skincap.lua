-- SPDX-License-Identifier: Apache-2.0
-- Wireshark dissector for the skincap wire format (docs/wire-format.md), protocol version 1.
-- Use: wireshark -X lua_script:tools/wireshark/skincap.lua capture.pcap
--   or copy it into ~/.local/lib/wireshark/plugins/.
-- Datagrams are recognised by their magic on any UDP port (heuristic), and on the port of the
-- preference "skincap.udp_port" (default 47800). Fields: skincap.* (see the field list below);
-- skincap.checksum_good says whether the CRC-32C matches.

local p = Proto("skincap", "skincap mesh stream")

local types = { [1] = "frame fragment", [2] = "announce" }
local F = {
  magic = ProtoField.uint32("skincap.magic", "Magic", base.HEX),
  version = ProtoField.uint8("skincap.version", "Version"),
  type = ProtoField.uint8("skincap.type", "Packet type", base.DEC, types),
  flags = ProtoField.uint8("skincap.flags", "Flags", base.HEX),
  flag_key = ProtoField.bool("skincap.flags.keyframe", "Keyframe (grid coordinates)", 8, nil, 0x01),
  flag_meta = ProtoField.bool("skincap.flags.meta", "Metadata block", 8, nil, 0x02),
  flag_periodic = ProtoField.bool("skincap.flags.periodic", "Periodic topology (period_u/v)", 8, nil, 0x04),
  stream_id = ProtoField.uint32("skincap.stream_id", "Stream id", base.HEX),
  topology_id = ProtoField.uint32("skincap.topology_id", "Topology id"),
  frame_id = ProtoField.uint64("skincap.frame_id", "Frame id"),
  capture_ns = ProtoField.int64("skincap.capture_ns", "Capture (mid-exposure) [ns, box clock]"),
  transmit_ns = ProtoField.int64("skincap.transmit_ns", "Transmit [ns, box clock]"),
  fragment_index = ProtoField.uint16("skincap.fragment_index", "Fragment index"),
  fragment_count = ProtoField.uint16("skincap.fragment_count", "Fragment count"),
  first_vertex = ProtoField.uint32("skincap.first_vertex", "First vertex"),
  vertex_count = ProtoField.uint16("skincap.vertex_count", "Vertices in fragment"),
  payload_bytes = ProtoField.uint16("skincap.payload_bytes", "Payload bytes"),
  crc32c = ProtoField.uint32("skincap.crc32c", "CRC-32C", base.HEX),
  checksum_good = ProtoField.bool("skincap.checksum_good", "CRC-32C good"),
  -- metadata block (fragment 0)
  n_triangulated = ProtoField.uint32("skincap.meta.triangulated", "Vertices triangulated (state 0)"),
  n_one_view = ProtoField.uint32("skincap.meta.one_view", "Vertices at reduced precision (state 1: one view, or two views at a grazing angle)"),
  n_interpolated = ProtoField.uint32("skincap.meta.interpolated", "Vertices interpolated (state 2)"),
  n_lost = ProtoField.uint32("skincap.meta.lost", "Vertices lost (state 3)"),
  edge_mean_mm = ProtoField.double("skincap.meta.edge_mean_mm", "Edge length mean mu [mm]"),
  edge_sigma_mm = ProtoField.double("skincap.meta.edge_sigma_mm", "Edge length sigma [mm]"),
  latency_ns = ProtoField.int64("skincap.meta.processing_latency_ns", "Processing latency [ns]"),
  dropped = ProtoField.uint32("skincap.meta.dropped_frames", "Dropped frames (cumulative)"),
  unpaired = ProtoField.uint32("skincap.meta.unpaired_frames", "Unpaired frames (cumulative)"),
  late_triggers = ProtoField.uint32("skincap.meta.late_triggers", "Late triggers (cumulative)"),
  failed_sends = ProtoField.uint32("skincap.meta.failed_sends", "Failed sends (cumulative)"),
  total_vertices = ProtoField.uint32("skincap.total_vertices", "Vertices in the topology"),
  period_u = ProtoField.uint16("skincap.period_u", "Grid period along u (0: open)"),
  period_v = ProtoField.uint16("skincap.period_v", "Grid period along v (0: open)"),
  bitstream = ProtoField.bytes("skincap.bitstream", "Vertex bitstream"),
  -- announce
  keyframe_interval = ProtoField.uint16("skincap.announce.keyframe_interval", "Keyframe interval [frames]"),
  max_payload = ProtoField.uint16("skincap.announce.max_payload_bytes", "Max payload bytes"),
  frame_rate_mhz = ProtoField.uint32("skincap.announce.frame_rate_mhz", "Frame rate [mHz]"),
  a_vertex_count = ProtoField.uint32("skincap.announce.vertex_count", "Vertices in the topology"),
  box_name = ProtoField.string("skincap.box_name", "Box name"),
}
local list = {}
for _, f in pairs(F) do list[#list + 1] = f end
p.fields = list

p.prefs.udp_port = Pref.uint("UDP port", 47800, "UDP port decoded as skincap (0: heuristic only)")

-- CRC-32C (Castagnoli, reflected 0x82F63B78) over the header with its crc field as zero, then
-- the payload.
local crc_table = {}
for i = 0, 255 do
  local c = i
  for _ = 1, 8 do
    if bit32.band(c, 1) ~= 0 then c = bit32.bxor(bit32.rshift(c, 1), 0x82F63B78)
    else c = bit32.rshift(c, 1) end
  end
  crc_table[i] = c
end
local function crc32c(tvb)
  local c = 0xFFFFFFFF
  local n = tvb:len()
  local bytes = tvb:bytes()
  for i = 0, n - 1 do
    local b = bytes:get_index(i)
    if i >= 52 and i < 56 then b = 0 end
    c = bit32.bxor(bit32.rshift(c, 8), crc_table[bit32.band(bit32.bxor(c, b), 0xFF)])
  end
  return bit32.bnot(c)
end

local HEADER = 56
local META = 56
local MAGIC = 0x50434B53

local function dissect(tvb, pinfo, root)
  if tvb:len() < HEADER or tvb(0, 4):le_uint() ~= MAGIC then return 0 end
  pinfo.cols.protocol = "SKCP"
  local t = root:add(p, tvb(), "skincap")
  t:add_le(F.magic, tvb(0, 4))
  t:add_le(F.version, tvb(4, 1))
  local version = tvb(4, 1):uint()
  if version ~= 1 then
    pinfo.cols.info = "skincap, protocol version " .. version .. " (this dissector reads 1)"
    return tvb:len()
  end
  local ptype = tvb(5, 1):uint()
  local flags = tvb(6, 1):uint()
  t:add_le(F.type, tvb(5, 1))
  local ft = t:add_le(F.flags, tvb(6, 1))
  ft:add(F.flag_key, tvb(6, 1))
  ft:add(F.flag_meta, tvb(6, 1))
  ft:add(F.flag_periodic, tvb(6, 1))
  t:add_le(F.stream_id, tvb(8, 4))
  t:add_le(F.topology_id, tvb(12, 4))
  t:add_le(F.frame_id, tvb(16, 8))
  t:add_le(F.capture_ns, tvb(24, 8))
  t:add_le(F.transmit_ns, tvb(32, 8))
  t:add_le(F.fragment_index, tvb(40, 2))
  t:add_le(F.fragment_count, tvb(42, 2))
  t:add_le(F.first_vertex, tvb(44, 4))
  t:add_le(F.vertex_count, tvb(48, 2))
  t:add_le(F.payload_bytes, tvb(50, 2))
  t:add_le(F.crc32c, tvb(52, 4))
  local payload = tvb(50, 2):le_uint()
  if tvb:len() ~= HEADER + payload then
    t:add_expert_info(PI_MALFORMED, PI_ERROR, "datagram size disagrees with payload_bytes")
    return tvb:len()
  end
  local good = crc32c(tvb) == tvb(52, 4):le_uint()
  t:add(F.checksum_good, good)
  local frame_id = tvb(16, 8):le_uint64()
  if ptype == 2 then
    if payload >= 13 then
      t:add_le(F.keyframe_interval, tvb(HEADER, 2))
      t:add_le(F.max_payload, tvb(HEADER + 2, 2))
      t:add_le(F.frame_rate_mhz, tvb(HEADER + 4, 4))
      t:add_le(F.a_vertex_count, tvb(HEADER + 8, 4))
      local len = tvb(HEADER + 12, 1):uint()
      if payload == 13 + len then
        t:add(F.box_name, tvb(HEADER + 13, len))
        pinfo.cols.info = string.format("announce \"%s\" stream 0x%08x, last frame %s",
          tvb(HEADER + 13, len):string(), tvb(8, 4):le_uint(), tostring(frame_id))
      end
    end
    return tvb:len()
  end
  local off = HEADER
  if bit32.band(flags, 0x02) ~= 0 and payload >= META then
    local m = t:add(p, tvb(off, META), "Frame metadata")
    m:add_le(F.n_triangulated, tvb(off, 4))
    m:add_le(F.n_one_view, tvb(off + 4, 4))
    m:add_le(F.n_interpolated, tvb(off + 8, 4))
    m:add_le(F.n_lost, tvb(off + 12, 4))
    m:add_le(F.edge_mean_mm, tvb(off + 16, 8))
    m:add_le(F.edge_sigma_mm, tvb(off + 24, 8))
    m:add_le(F.latency_ns, tvb(off + 32, 8))
    m:add_le(F.dropped, tvb(off + 40, 4))
    m:add_le(F.unpaired, tvb(off + 44, 4))
    m:add_le(F.late_triggers, tvb(off + 48, 4))
    m:add_le(F.failed_sends, tvb(off + 52, 4))
    off = off + META
  end
  if bit32.band(flags, 0x01) ~= 0 and tvb:len() >= off + 4 then
    t:add_le(F.total_vertices, tvb(off, 4))
    off = off + 4
    -- A topology closed on itself (a sleeve's seam): its period follows total_vertices.
    if bit32.band(flags, 0x04) ~= 0 and tvb:len() >= off + 4 then
      t:add_le(F.period_u, tvb(off, 2))
      t:add_le(F.period_v, tvb(off + 2, 2))
      off = off + 4
    end
  end
  if tvb:len() > off then t:add(F.bitstream, tvb(off)) end
  local first = tvb(44, 4):le_uint()
  local n = tvb(48, 2):le_uint()
  pinfo.cols.info = string.format("%s %s fragment %d/%d vertices %d..%d stream 0x%08x%s",
    bit32.band(flags, 0x01) ~= 0 and "keyframe" or "frame", tostring(frame_id),
    tvb(40, 2):le_uint(), tvb(42, 2):le_uint(), first, first + n - 1, tvb(8, 4):le_uint(),
    good and "" or " [bad CRC-32C]")
  return tvb:len()
end

function p.dissector(tvb, pinfo, root) return dissect(tvb, pinfo, root) end

local function heuristic(tvb, pinfo, root)
  if tvb:len() < HEADER or tvb(0, 4):le_uint() ~= MAGIC then return false end
  dissect(tvb, pinfo, root)
  return true
end
p:register_heuristic("udp", heuristic)

local registered_port = 0
function p.prefs_changed()
  local udp = DissectorTable.get("udp.port")
  if registered_port ~= 0 then udp:remove(registered_port, p) end
  registered_port = p.prefs.udp_port
  if registered_port ~= 0 then udp:add(registered_port, p) end
end
DissectorTable.get("udp.port"):add(47800, p)
registered_port = 47800
