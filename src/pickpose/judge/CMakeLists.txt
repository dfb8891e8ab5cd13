# judge: real object vs printed photo from the depth image at a candidate pose
# (PVNet picking paper, seed 001 Sec. 3.3, Eq. 6-7, Table 1; docs/judge.md).
pickpose_library(judge
  SOURCES judge.cpp
  DEPS pickpose::core pickpose::geometry)
pickpose_test(judge_test SOURCES judge_test.cpp DEPS pickpose::judge)
