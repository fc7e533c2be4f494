"""``avid-warp bench members``: campaign members per second (``avid_warp.campaign.members.bench_members``):
debris_field.toml members (one satellite and its own seeded debris cloud, conjunction screening), batched
as groups of one population in one launch vs one member per launch, in the same process."""

from ..campaign.members import bench_members


def add_arguments(parser):
    parser.add_argument("--members", type=int, default=32, help="members per measurement")
    parser.add_argument("--objects", type=int, default=21, help="objects per member (1 satellite + debris)")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated span of a member [s]")
    parser.add_argument("--device", default="cpu", help="Warp device (cpu, cuda:0)")
    parser.add_argument("--max-batch", type=int, default=None, help="members per launch when batched (default: all)")
    parser.add_argument("--single", action="store_true", help="also time one member per launch (the baseline)")
    parser.add_argument("--outcomes", default=None, metavar="NAMES",
                        help="comma-separated outcomes each member reports (default all; without n_collisions "
                             "only the satellite's pairs are screened, as in a campaign asking for collided, "
                             "min_miss, t_collision)")
    parser.add_argument("--prefetch", action="store_true",
                        help="also time batched with the next launch's members loaded in a thread meanwhile")


def main(args):
    outcomes = None if args.outcomes is None else [name.strip() for name in args.outcomes.split(",") if name.strip()]
    kw = {"n_members": args.members, "objects_per_member": args.objects, "duration": args.duration,
          "outcomes": outcomes}
    bench_members(args.device, n_members=min(args.members, 2), objects_per_member=args.objects,
                  duration=min(args.duration, 60.0), outcomes=outcomes)  # warm-up: kernel compile and load, not timed
    print(f"# bench members: {args.device}, {args.members} members x {args.objects} objects x {args.duration:g} s")
    print(f"{'mode':>8} {'members':>8} {'wall s':>9} {'members/s':>10} {'members/min':>12} {'obj-s/s':>10} failed")
    modes = [("batched", True, False)] + ([("prefetch", True, True)] if args.prefetch else []) + (
        [("single", False, False)] if args.single else [])
    rates = {}
    for label, batch, prefetch in modes:
        out = bench_members(args.device, batch=batch, max_batch=args.max_batch, prefetch=prefetch, **kw)
        rates[label] = out["members_per_s"]
        obj_s = out["members"] * args.objects * args.duration / out["seconds"]
        print(f"{label:>8} {out['members']:8d} {out['seconds']:9.2f} {out['members_per_s']:10.3g} "
              f"{out['members_per_min']:12.4g} {obj_s:10.3g} {len(out['failed'])}", flush=True)
    if len(rates) == 2:
        print(f"# batched / single: {rates['batched'] / rates['single']:.2f}x")
