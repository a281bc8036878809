// rack, the tool rack (station rack): six slots, each with an occupancy sensor (slotNOccupied) and an
// RFID reader (slotNEpc("urn:epc:...")): what rests where is what the readers read.
gripper(gr1, two_finger).
gripper(gr2, two_finger).
gripper(gr3, pneumatic).
gripper(gr4, pneumatic).
gripper(gr5, two_finger).
gripper(gr6, pneumatic).
epc(gr1, "urn:epc:id:sgtin:4012345.066601.1").
epc(gr2, "urn:epc:id:sgtin:4012345.066601.2").
epc(gr3, "urn:epc:id:sgtin:4012345.066602.1").
epc(gr4, "urn:epc:id:sgtin:4012345.066602.2").
epc(gr5, "urn:epc:id:sgtin:4012345.066601.3").
epc(gr6, "urn:epc:id:sgtin:4012345.066602.3").

inSlot(G, slot1) :- slot1Epc(E) & epc(G, E).
inSlot(G, slot2) :- slot2Epc(E) & epc(G, E).
inSlot(G, slot3) :- slot3Epc(E) & epc(G, E).
inSlot(G, slot4) :- slot4Epc(E) & epc(G, E).
inSlot(G, slot5) :- slot5Epc(E) & epc(G, E).
inSlot(G, slot6) :- slot6Epc(E) & epc(G, E).

// a slot is free when its sensor says so: askOne freeSlot(S), freeGripper(Kind, G)
freeSlot(slot1) :- not slot1Occupied.
freeSlot(slot2) :- not slot2Occupied.
freeSlot(slot3) :- not slot3Occupied.
freeSlot(slot4) :- not slot4Occupied.
freeSlot(slot5) :- not slot5Occupied.
freeSlot(slot6) :- not slot6Occupied.
freeGripper(Kind, G) :- gripper(G, Kind) & inSlot(G, _).

+slot5Occupied[source(percept)] <- .print("something arrived in slot5").
+slot6Occupied[source(percept)] <- .print("something arrived in slot6").
