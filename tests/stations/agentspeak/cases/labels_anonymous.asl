// anonymous plan labels: @[atomic] makes an atomic plan, @[note(x)] and @[a,b] only annotate;
// a named label keeps its annotations. Expected output: Jason 3.3.2's
!b.
!a.
!c.
@[atomic] +!a <- .print(a1); .print(a2); .print(a3).
@[note(x), other] +!b <- .print(b1); .print(b2); .print(b3).
@named[atomic] +!c <- .print(c1); .print(c2).
@[] +!d <- .print(d).
