static m_real m_math_fabs(m_real x) {
  return M_FABS(x);
}

/* mth:(x[2])->(y[2]) */
static int m_math_f0(const m_real** arg, m_real** res, int* iw, m_real* w, int mem) {
  (void)iw; (void)w; (void)mem;
  m_real a0, a1;
  a0=arg[0][0];
  a1=arg[0][1];
  a1=M_ATAN2(a0,a1);
  res[0][0]=a1;
  a0=m_math_fabs(a0);
  a1=M_SQRT(a0);
  a0=(a1*a0);
  res[0][1]=a0;
  return 0;
}
