// a failure inside a failure plan drops the intention
!start.
+!start <- !g; .print("not printed").
+!g <- .fail.
-!g <- .print("handling g"); .fail(error(again)).
