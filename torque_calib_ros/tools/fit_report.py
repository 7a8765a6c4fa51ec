"""What `fit` prints after the sensor table: the links' weight and the goodness of fit."""

MM = 1e3   # per m


def _mm(vector):
    return '(' + ', '.join(f'{MM * v:.1f}' for v in vector) + ')'


def print_link_table(cal, out):
    """Per link: URDF vs identified mass and CoM, then what the data leave undetermined."""
    inertia = cal.link_inertia
    if inertia is None:
        return
    out.write(f'link inertials: {inertia.note}\n')
    if inertia.source == 'identified':
        out.write(f'{"link":<18}{"URDF kg":>9}{"identified kg":>20}  '
                  f'{"URDF CoM mm":<24}identified CoM mm (+- one sigma)\n')
        for k in inertia.links:
            mass = f'{k.mass:.3f} +- {k.mass_std:.3f}'
            out.write(f'{k.link:<18}{k.urdf_mass:>9.3f}{mass:>20}  {_mm(k.urdf_com):<24}'
                      f'{_mm(k.com)} +- {_mm(k.com_std)}\n')
    for weak in inertia.weak:
        out.write(f'  not determined by the data: {weak.text()}\n')


def print_goodness(cal, out):
    fitness = cal.goodness_of_fit
    if not fitness:
        return
    prefix = 'warning: ' if fitness['mismatch'] else 'fit: '
    out.write(prefix + fitness['summary'] + '\n')
