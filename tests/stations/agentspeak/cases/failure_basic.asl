// -!g runs for the innermost goal with a relevant -! plan; then the intention goes on after it
!start.
+!start <- .print("begin"); !a; .print("after a").
+!a <- !b; .print("not printed").
+!b <- .print("in b"); .fail.
-!a[error(E), error_msg(M)] <- .print("recovering a: ", E, " ", M).
