!start.
+!start <- .send(carol, tell, hi); .print("not printed").
-!start[error(E), error_msg(M)] <- .print("send failed: ", E, ": ", M).
