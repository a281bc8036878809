// an if (or elif/else) as a plan's last formula ends the plan with its block's last formula,
// in the same cycle, as Jason's ClrInt does: a_after comes right after b4
!a.
!b.
+!a <- !s; .print(a_after); !s2; .print(a_after2).
+!s <- if (true) { .print(s1) }.
+!s2 <- if (false) { .print(no) } elif (true) { if (true) { .print(s2) } } else { .print(no) }.
+!b <- .print(b1); .print(b2); .print(b3); .print(b4); .print(b5); .print(b6); .print(b7); .print(b8); .print(b9); .print(b10).
