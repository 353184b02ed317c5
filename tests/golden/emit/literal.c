/* lit:(x[2])->(y[2]) */
static int m_literal_f0(const m_real** arg, m_real** res, int* iw, m_real* w, int mem) {
  (void)iw; (void)w; (void)mem;
  m_real a0, a1, a2;
  a0=arg[0][0];
  a1=M_SIN(a0);
  a2=M_LIT(1.0000000000000000e-03);
  a1=(a2*a1);
  a2=M_LIT(2.5000000000000000e+00);
  a0=(a2*a0);
  a0=(a0+a1);
  res[0][0]=a0;
  a0=arg[0][1];
  a0=(a2*a0);
  a0=(a0+a1);
  res[0][1]=a0;
  return 0;
}
