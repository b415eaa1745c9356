// amarlc's own: a sender that retransmits until its message is acknowledged or it gives up after two tries,
// with one unnamed reward structure (one per attempt), as the PRISM case studies often declare theirs
dtmc

module sender
  s : [0..3] init 0; // 0, 1: the first and second attempt; 2: delivered; 3: given up
  [send] s=0 -> 0.8:(s'=2) + 0.2:(s'=1);
  [send] s=1 -> 0.8:(s'=2) + 0.2:(s'=3);
endmodule

label "delivered" = s=2;

rewards
  [send] true : 1;
endrewards
