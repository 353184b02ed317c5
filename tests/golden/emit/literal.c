/* lit:(x[2])->(y[2]) */
static int m_literal_f0(const m_real** arg, m_real** res, int* iw, m_real* w, int mem) {
  (void)iw; (void)w; (void)mem;
  m_real a0, a1, a2, a3;
  a0=M_LIT(2.5000000000000000e+00);
  a1=arg[0][0];
  a2=(a0*a1);
  a3=M_LIT(1.0000000000000000e-03);
  a1=M_SIN(a1);
  a1=(a3*a1);
  a2=(a2+a1);
  res[0][0]=a2;
  a2=arg[0][1];
  a0=(a0*a2);
  a0=(a0+a1);
  res[0][1]=a0;
  return 0;
}
