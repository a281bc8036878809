// without a handler the intention is dropped with a warning; other intentions go on
!first.
!second.
+!first <- .print("first"); !missing(3); .print("not printed").
+!second <- .print("second 1"); .print("second 2"); .print("second 3").
