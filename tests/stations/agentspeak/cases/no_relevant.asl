!start.
+!start <- .print("calling"); !nothing(1).
-!start[error(E), error_msg(M)] <- .print(E, ": ", M).
