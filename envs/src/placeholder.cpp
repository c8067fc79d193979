// placeholder until the environments land
