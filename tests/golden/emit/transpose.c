/* tr:(A[2x3])->(At[3x2]) */
static int m_transpose_f0(const m_real** arg, m_real** res, int* iw, m_real* w, int mem) {
  (void)iw; (void)w; (void)mem;
  m_real a0;
  a0=arg[0][0];
  res[0][0]=a0;
  a0=arg[0][2];
  res[0][1]=a0;
  a0=arg[0][4];
  res[0][2]=a0;
  a0=arg[0][1];
  res[0][3]=a0;
  a0=arg[0][3];
  res[0][4]=a0;
  a0=arg[0][5];
  res[0][5]=a0;
  return 0;
}
