/* a block comment
   over several lines */
// a line comment
!start. // trailing comment
+!start <- .print("comments ok" /* inline */).
