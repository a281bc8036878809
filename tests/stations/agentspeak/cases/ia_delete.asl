// .delete: a number is a position (two numbers a range), strings lose every match, other
// terms are deleted from a list by unification. Expected output: Jason 3.3.2's
!start.
+!start <-
    .delete(1, [a,b,c,d], L1); .print(L1);
    .delete(0, 2, [a,b,c,d], L2); .print(L2);
    .delete(b, [a,b,c,b], L3); .print(L3);
    .delete(p(_), [p(1),q(1),p(2)], L4); .print(L4);
    .delete(2, [1,2,3], L5); .print(L5);
    .delete(1, "abc", S1); .print(S1);
    .delete(1, 3, "abcde", S2); .print(S2);
    .delete("b", "abcb", S3); .print(S3);
    .delete("a", bab(a), S4); .print(S4);
    .delete(9, "abc", S5); .print(S5);
    .delete(7, [a], L6); .print(L6);
    .print(done).
